"""`nozzlepath plan` (being written)."""


def add_parser(sub):
    return sub.add_parser("plan", help="(not yet available)")


def run(args):
    raise SystemExit("nozzlepath plan: not yet available")
