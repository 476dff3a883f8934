"""``python -m medrob_gym.configs ALGO``: print the path of the shipped ``ALGO.yml``.

For tools that take a file path, from an installed package (where ``configs/`` is not in the
current folder), e.g. ``python -m rl_zoo3.train ... --conf-file "$(python -m medrob_gym.configs
ppo)"``. With no argument it lists the shipped files.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from medrob_gym.rl.config import CONFIG_DIR


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    names = sorted(p.stem for p in CONFIG_DIR.glob("*.yml"))
    if not args:
        print("\n".join(str(CONFIG_DIR / f"{n}.yml") for n in names))
        return 0
    if len(args) > 1 or args[0] not in names:
        print(
            f"python -m medrob_gym.configs: error: {' '.join(args)!s} is not one shipped "
            f"config; give one of: {', '.join(names)}",
            file=sys.stderr,
        )
        return 2
    print(CONFIG_DIR / f"{args[0]}.yml")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
