"""`nozzlepath simulate` (being written)."""


def add_parser(sub):
    return sub.add_parser("simulate", help="(not yet available)")


def run(args):
    raise SystemExit("nozzlepath simulate: not yet available")
