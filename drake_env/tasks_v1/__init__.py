"""The v1 tasks, one file each (a :class:`drake_env.task_env.TaskEnv` subclass); registered in ``drake_env``."""
