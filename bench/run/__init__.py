"""The run: a plan's jobs sent to an executor (local processes or Ray), their results stored as they finish, a run
resumed, carried to another machine, or estimated before it starts."""
