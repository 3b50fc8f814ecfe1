"""``python -m symabs``: the same as the ``symabs`` console script."""

from .cli.main import entry

if __name__ == "__main__":
    entry()
