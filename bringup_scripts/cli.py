"""What the command lines share: an argument parser whose errors are one line."""

import argparse


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``prog: reason (see prog --help)``), exit code 2."""

    def error(self, message):
        """Print the reason on one line and exit 2 (argparse prints the usage first)."""
        self.exit(2, f'{self.prog}: {message} (see {self.prog} --help)\n')
