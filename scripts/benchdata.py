"""Where the scripts find the public benchmark data and the peer runners: the
`--data DIR` and `--bench DIR` options the benchmark and check scripts share."""
import os, sys
from pathlib import Path

DEFAULT_DATA = Path(__file__).resolve().parent.parent / ".." / "shared" / "data"


def add_options(ap, data_holds, bench_holds):
    """Adds `--data` (the public benchmark data, holding `data_holds`) and
    `--bench` (the peer runners, holding `bench_holds`) to the argument parser."""
    ap.add_argument("--data", metavar="DIR", default=str(DEFAULT_DATA),
                    help="the public benchmark data, with %s (default: ../shared/data "
                    "from the repository root)" % data_holds)
    ap.add_argument("--bench", metavar="DIR", default=None,
                    help="the peer runners, with %s (default: bench/ beside --data, "
                    "i.e. ../shared/bench)" % bench_holds)


def need_dir(path, what, hint):
    """`path` if it is a folder, else exit with a message that names the script,
    what was missing and the option to give."""
    if not os.path.isdir(path):
        sys.exit("%s: no %s at %s; %s" % (os.path.basename(sys.argv[0]), what, os.path.normpath(path), hint))
    return path


def bench_dir(a, what):
    """The peer runners' folder: `--bench`, else bench/ beside `--data`."""
    return need_dir(a.bench or os.path.join(a.data, "..", "bench"), what, "give their folder with --bench DIR")
