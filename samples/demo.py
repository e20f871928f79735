"""`make demo`: build the samples, convert a table, render a turntable, print the paths."""
import argparse
import sys


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="out/demo")
    ap.parse_args()
    print("demo: nothing to do yet", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
