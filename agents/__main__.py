"""``python -m agents NAME --robot ID --session S --connect tcp/127.0.0.1:PORT``: the same as ``testbed agent``."""

from __future__ import annotations

import argparse
import os
import sys

from agents import CONTROLLERS
from agents.runtime import PASSWORD_VARIABLE


def build_parser(prog: str = "python -m agents") -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description="Run one robot's controller against a live emulator "
                                     "or a hardware bridge over zenoh.")
    parser.add_argument("controller", choices=sorted(CONTROLLERS), metavar="NAME",
                        help=f"one of {', '.join(sorted(CONTROLLERS))}")
    parser.add_argument("--robot", type=int, required=True, metavar="ID")
    parser.add_argument("--session", required=True, metavar="S", help="the session id the emulator printed")
    parser.add_argument("--connect", required=True, metavar="ENDPOINT", help="e.g. tcp/127.0.0.1:7447")
    parser.add_argument("--timeout-s", type=float, default=30.0, help="how long to wait for the emulator")
    parser.add_argument("--user", default=None, help="zenoh user (usrpwd authentication)")
    parser.add_argument("--password", default=os.environ.get(PASSWORD_VARIABLE),
                        help=f"zenoh password (default: ${PASSWORD_VARIABLE}; a command line is visible to others)")
    parser.add_argument("--zenoh-config", default=None, metavar="FILE", help="a zenoh JSON5 config (e.g. TLS)")
    return parser


def main(argv: list[str] | None = None, prog: str = "python -m agents") -> int:
    args = build_parser(prog).parse_args(argv)
    from agents.runtime import Refused, run_agent

    try:
        return run_agent(args.robot, args.session, args.connect, args.controller, args.timeout_s, args.user,
                         args.password, args.zenoh_config)
    except (TimeoutError, Refused) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except Exception as e:  # zenoh said no (a bad endpoint, nobody to connect to): one line, exit 2
        from agents.runtime import zenoh_refusal

        line = zenoh_refusal(e)
        if line is None:
            raise
        print(f"error: --connect {args.connect}: {line}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
