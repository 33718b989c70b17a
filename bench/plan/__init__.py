"""The plan: suites read and checked, resolved with the command line into jobs, and the hash that names a run."""
