import sys

from hypoflow.support import interrupt


def _main() -> int:
    # SIGINT and SIGTERM are the command's from its first moment, before its modules load
    # (hypoflow.cli.main installs the same handler again for the console script)
    interrupt.install()
    try:
        from hypoflow.cli.main import main
    except KeyboardInterrupt:
        print(f"hypoflow: interrupted ({interrupt.signal_name()})", file=sys.stderr)
        return interrupt.exit_status()
    return main()


sys.exit(_main())
