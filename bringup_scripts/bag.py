"""
``quad_bag``: look into and export the MCAP bags the recorder writes.

    quad_bag info PATH [--json]
    quad_bag export PATH --format csv|npz --out DIR [--topics T ...]

PATH is a bag directory (``metadata.yaml`` + ``<name>_0.mcap``) or an .mcap file;
a crashed (unfinalized) recording is read up to its last complete chunk. Export
flattens each message to columns (``pose.pose.position.x``, ``velocity[2]``,
``header.stamp`` in float seconds) after ``log_time`` and ``publish_time`` (s):
one CSV per topic (``quad__odom.csv``), or one NPZ with a key ``<topic>/<column>``
(``quad/odom/pose.pose.position.x``).
"""

import csv
import datetime
import json
import os
import sys

from bringup_scripts import cli
import numpy as np
from quad_smc_nn.bag.export import flatten_message
from quad_smc_nn.bag.reader import read_messages, summary
from quad_smc_nn.bag.schema import BagError
from quad_smc_nn.files import atomic_path


def _when(ns) -> str:
    if ns is None:
        return '-'
    stamp = datetime.datetime.fromtimestamp(ns * 1e-9, tz=datetime.timezone.utc)
    return f'{stamp.isoformat(timespec="milliseconds")} ({ns * 1e-9:.9f})'


def _size(size: int) -> str:
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if size < 1024 or unit == 'GiB':
            return f'{size:.1f} {unit}' if unit != 'B' else f'{size} B'
        size /= 1024.0


def format_info(info: dict) -> str:
    """Return the text report of ``quad_smc_nn.bag.summary``."""
    finalized = ('yes' if info['finalized'] else
                 'NO (no summary: a crashed recording, scanned up to its last complete chunk)')
    lines = [
        f'path:        {info["path"]}',
        f'finalized:   {finalized}',
        f'size:        {_size(info["size_bytes"])}',
        f'compression: {", ".join(info["compression"]) or "unknown"}',
        f'duration:    {info["duration_s"]:.3f} s',
        f'start:       {_when(info["start_ns"])}',
        f'end:         {_when(info["end_ns"])}',
        f'messages:    {info["message_count"]}',
        'topics:',
    ]
    width = max([len(t) for t in info['topics']] + [5])
    type_width = max([len(e['type']) for e in info['topics'].values()] + [4])
    lines.append(f'  {"topic":<{width}}  {"type":<{type_width}}  {"count":>8}  '
                 f'{"rate (sim)":>12}  {"rate (wall)":>12}')
    for topic, entry in info['topics'].items():
        sim = entry.get('sim_rate_hz')
        sim = '-' if sim is None else f'{sim:.1f} Hz'
        wall = f'{entry["rate_hz"]:.1f} Hz'
        lines.append(f'  {topic:<{width}}  {entry["type"]:<{type_width}}  '
                     f'{entry["count"]:>8}  {sim:>12}  {wall:>12}')
    lines += record_lines(info.get('record'))
    return '\n'.join(lines)


def record_lines(record) -> list:
    """Return the lines that say whether the recording is complete, and its gaps."""
    if record is None:
        return ['record:      no record of completeness (a bag of another recorder, or '
                'an older one)']
    if record['complete']:
        return ['record:      complete (every message its writers published)']
    lines = ['record:      INCOMPLETE' + (f' (the writing stopped: {record["write_error"]})'
                                          if record.get('write_error') else '')]
    for gap in record['gaps']:
        after = '' if gap.get('after_s') is None else f' after t = {gap["after_s"]:.3f} s'
        before = ' to the end' if gap.get('to_end') else (
            '' if gap.get('before_s') is None else f' before t = {gap["before_s"]:.3f} s')
        lines.append(f'  {gap["topic"]}: {gap["missing"]:,} messages {gap["cause"]}'
                     f'{after}{before}')
    return lines


def collect(path: str, topics=None) -> dict:
    """Return {topic: (columns, rows)}: the flattened messages of each topic."""
    tables = {}
    for topic, _, log_time, publish_time, msg in read_messages(path, topics):
        columns, rows = tables.setdefault(topic, ({}, []))
        row = {'log_time': log_time * 1e-9, 'publish_time': publish_time * 1e-9}
        row.update(flatten_message(msg))
        for name in row:
            columns.setdefault(name, None)
        rows.append(row)
    return {topic: (list(columns), rows) for topic, (columns, rows) in tables.items()}


def file_stem(topic: str) -> str:
    """Return the file name stem of a topic's CSV ('/quad/odom' -> 'quad__odom')."""
    return topic.strip('/').replace('/', '__') or 'root'


def _column_array(values):
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, (bool, int, float)) for v in present):
        if len(present) == len(values):
            return np.asarray(values)
        return np.array([np.nan if v is None else float(v) for v in values])
    return np.array(['' if v is None else str(v) for v in values])


def export(path: str, fmt: str, out: str, topics=None) -> list:
    """Export a bag's topics to CSV files or one NPZ in ``out``; return the files written."""
    tables = collect(path, topics)
    if topics:
        missing = sorted(set(topics) - set(tables))
        if missing:
            raise BagError(f'no messages on {", ".join(missing)} in {path}')
    os.makedirs(out, exist_ok=True)
    written = []
    if fmt == 'csv':
        for topic, (columns, rows) in sorted(tables.items()):
            target = os.path.join(out, file_stem(topic) + '.csv')
            with atomic_path(target) as temporary, open(temporary, 'w', newline='',
                                                        encoding='utf-8') as stream:
                writer = csv.writer(stream)
                writer.writerow(columns)
                for row in rows:
                    writer.writerow(['' if row.get(c) is None else row[c] for c in columns])
            written.append(target)
    else:
        arrays = {}
        for topic, (columns, rows) in tables.items():
            for column in columns:
                arrays[f'{topic.strip("/")}/{column}'] = _column_array(
                    [row.get(column) for row in rows])
        name = os.path.basename(os.path.normpath(path))
        target = os.path.join(out, os.path.splitext(name)[0] + '.npz')
        with atomic_path(target) as temporary:
            np.savez(temporary, **arrays)
        written.append(target)
    return written


def build_parser() -> cli.Parser:
    """Return the command line parser."""
    parser = cli.Parser(prog='quad_bag', description=__doc__.split('\n\n')[0])
    commands = parser.add_subparsers(dest='command', required=True)
    info = commands.add_parser('info', help='topics, counts, rates, duration, finalized or not')
    info.add_argument('path', help='bag directory or .mcap file')
    info.add_argument('--json', action='store_true', help='print the summary as JSON')
    exporter = commands.add_parser('export', help='decoded fields as CSV or NPZ columns')
    exporter.add_argument('path', help='bag directory or .mcap file')
    exporter.add_argument('--format', choices=('csv', 'npz'), required=True)
    exporter.add_argument('--out', required=True, help='output directory')
    exporter.add_argument('--topics', nargs='+', help='topics to export (default: all)')
    return parser


def main(argv=None) -> int:
    """Run ``quad_bag``; return the exit code (2 for a missing or unreadable bag)."""
    args = build_parser().parse_args(argv)
    try:
        if args.command == 'info':
            info = summary(args.path)
            print(json.dumps(info, indent=2) if args.json else format_info(info))
        else:
            for target in export(args.path, args.format, args.out, args.topics):
                print(target)
    except (BagError, OSError) as exc:
        print(f'quad_bag: error: {exc}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
