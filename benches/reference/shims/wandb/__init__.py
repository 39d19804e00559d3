"""No-op stand-in for wandb (the reference scripts import it at the top; runs here log to CSV)."""


class _Run:
    name = ""


run = _Run()


def init(*args, **kwargs):
    return run


def log(*args, **kwargs):
    pass
