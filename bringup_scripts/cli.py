"""What the command lines share: an argument parser whose errors are one line."""

import argparse


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``prog: reason (see prog --help)``), exit code 2."""

    def error(self, message):
        """Print the reason on one line and exit 2 (argparse prints the usage first)."""
        self.exit(2, f'{self.prog}: {message} (see {self.prog} --help)\n')


def add_engine_options(parser):
    """--engine and --address, shared by quad_study and quad_bringup study."""
    from quad_smc_nn.analysis.campaign import ENGINES
    parser.add_argument('--engine', choices=ENGINES, default='local',
                        help='local (default): on this machine; ray: Ray tasks, on a local Ray '
                        'instance or the cluster at --address')
    parser.add_argument('--address', default=None, metavar='HOST:PORT',
                        help='with --engine ray: the Ray cluster (default: $RAY_ADDRESS, else '
                        'a local instance)')
