"""A plug-in module whose own code fails at import (the bad-input tests name it as an agent)."""

raise RuntimeError("this module is broken on purpose")
