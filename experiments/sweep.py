"""Placeholder: this subcommand is being written."""


def add_arguments(parser) -> None:
    pass


def main(args) -> int:
    raise ValueError("not implemented yet")
