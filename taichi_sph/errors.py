"""Exceptions that end a run, each with its process exit code."""

EXIT_DONE = 0
EXIT_BAD_INPUT = 2
EXIT_NUMERICAL_FAILURE = 3
EXIT_INTERRUPTED = 130        # 128 + SIGINT: stopped on request, checkpoint and outputs written


class TaichiSphError(Exception):
    """Base class of the errors the CLI turns into a message and an exit code."""

    exit_code = 1


class InputError(TaichiSphError):
    """Bad input (scene, option, override). Holds every problem found, one message each."""

    exit_code = EXIT_BAD_INPUT

    def __init__(self, messages):
        if isinstance(messages, str):
            messages = [messages]
        self.messages = list(messages)
        super().__init__("\n".join(self.messages))


class BackendError(InputError):
    """The requested Taichi arch is not available on this machine."""


class NumericalFailure(TaichiSphError):
    """NaN/inf, a collapsing time step or a similar failure; says where and when."""

    exit_code = EXIT_NUMERICAL_FAILURE
