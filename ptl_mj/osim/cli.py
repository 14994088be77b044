"""``python -m ptl_mj.osim convert IN.osim -o OUT.xml [--check REPORT_DIR]``.

Converts an OpenSim 4 model (bodies, joints, Thelen2003Muscle paths) to the MJCF of
``docs/own_arm.md`` (:mod:`ptl_mj.osim.convert`); ``--check`` compares the result with OpenSim 4.6
(:mod:`ptl_mj.osim.check`), writes ``REPORT_DIR/report.json`` and a figure per muscle and prints
the worst figures. Bad input (malformed XML, a joint or muscle that cannot be mapped, a missing
mesh, an unwritable output) is one ``error:`` line naming the element or file, exit status 2,
and nothing is written.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from ptl_mj.commands import CommandError, command
from ptl_mj.files import atomic_write


def _writable(path: Path, what: str, directory: bool = False) -> None:
    if directory:
        if path.exists() and not path.is_dir():
            raise CommandError(f"{what} {path}: exists and is not a directory")
        parent = path if path.is_dir() else path.parent
    else:
        if path.is_dir():
            raise CommandError(f"{what} {path}: is a directory")
        parent = path.parent
    if not parent.is_dir():
        raise CommandError(f"{what} {path}: no directory {parent}")
    if not os.access(parent, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise CommandError(f"{what} {path}: not writable")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ptl_mj.osim", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    c = sub.add_parser("convert", help="convert an .osim to MJCF")
    c.add_argument("source", type=Path, metavar="IN.osim")
    c.add_argument("-o", "--out", type=Path, required=True, metavar="OUT.xml")
    c.add_argument("--check", type=Path, metavar="REPORT_DIR", help="compare with OpenSim 4.6 and write a report here")
    c.add_argument("--skip-unsupported", action="store_true",
                   help="leave out (and list) forces, constraints, contact and controllers that cannot be mapped")
    c.add_argument("--skip-missing-meshes", action="store_true", help="draw no mesh where a mesh file is not found")
    c.add_argument("--geometry", type=Path, action="append", default=[], metavar="DIR",
                   help="another folder to look for meshes in (repeatable)")
    c.add_argument("--hand", metavar="MARKER", help="the marker that becomes the site 'hand'")
    args = parser.parse_args(argv)

    from ptl_mj.osim.convert import Options, convert

    if args.out.suffix.lower() != ".xml":
        raise CommandError(f"-o {args.out}: the MJCF must end in .xml")
    _writable(args.out, "-o")
    if args.check is not None:
        _writable(args.check, "--check", directory=True)
    options = Options(args.skip_unsupported, args.skip_missing_meshes, tuple(args.geometry), args.hand)
    result = convert(args.source, options)
    atomic_write(args.out, result.text)
    n_muscles, n_coords = len(result.osim.muscles), len(result.layout.coordinates)
    print(f"wrote {args.out}: {n_muscles} Thelen muscles, {n_coords} coordinates, converted in {result.seconds:.2f} s")
    for item in result.skipped:
        print(f"  left out: {item}")
    if result.missing_meshes:
        print(f"  meshes not found (not drawn): {', '.join(result.missing_meshes)}")
    for choice in result.choices:
        print(f"  {choice.muscle}: {choice.what} -> {choice.chosen} "
              f"(max |dL| {choice.max_dl * 1e3:.2f} mm on the fit's grid)")
    if args.check is not None:
        from ptl_mj.osim import check

        started = time.perf_counter()
        report = check.run(result, result.text, args.check)
        print(f"checked against OpenSim 4.6 in {time.perf_counter() - started:.0f} s: {args.check / 'report.json'}")
        for line in check.summary(report):
            print(f"  {line}")
    return 0


main = command()(main)

if __name__ == "__main__":
    sys.exit(main())
