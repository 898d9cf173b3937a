"""ftc-params: the installed config/*.yaml and the parameter tables of docs/parameters.md,
generated from the components' parameter specs (ftc_common.paramspec), so that neither can
disagree with what the nodes declare.

    ftc-params --check [--root DIR]   exit 1 and name what differs (a test runs this)
    ftc-params --write [--root DIR]   rewrite the config files and the tables

DIR is the repository (default: $FTC_ROOT or the working directory). In docs/parameters.md
each table stands between `<!-- params:NODE -->` and `<!-- /params:NODE -->`.
"""
from __future__ import annotations

import argparse
import os
import re
import sys
from pathlib import Path


def specs() -> list[tuple[str, str, object]]:
    """(package, config file name, spec) of every node."""
    from fault_observer.params import SPEC as OBSERVER
    from ftc_controller.params import SPEC as CONTROLLER
    from manip_plant.params import SPEC as PLANT
    from netdelay_relay.params import SPEC as RELAY

    from .live_view_params import SPEC as LIVE_VIEW
    from .recorder_params import SPEC as RECORDER
    return [('manip_plant', 'plant.yaml', PLANT), ('netdelay_relay', 'relay.yaml', RELAY),
            ('fault_observer', 'observer.yaml', OBSERVER),
            ('ftc_controller', 'controller.yaml', CONTROLLER),
            ('ftc_bringup', 'recorder.yaml', RECORDER),
            ('ftc_bringup', 'live_view.yaml', LIVE_VIEW)]


PARAMETERS_DOC = 'docs/parameters.md'
HEADER = ('Generated from {module} by `ftc-params --write`; edit the spec, not this file.\n'
          'Every parameter at its default.')


def config_text(package: str, spec) -> str:
    module = (f'ftc_bringup/{spec.node}_params.py' if package == 'ftc_bringup'
              else f'{package}/params.py')
    return spec.config_yaml(HEADER.format(module=module))


def _block(node: str) -> re.Pattern:
    return re.compile(rf'(<!-- params:{node} -->\n)(.*?)(\n<!-- /params:{node} -->)', re.S)


def expected(root: Path) -> dict[Path, str]:
    """{file: the text it must have}."""
    out = {}
    doc = root / PARAMETERS_DOC
    readme = doc.read_text()
    for package, name, spec in specs():
        out[root / 'ros_ws' / 'src' / package / 'config' / name] = config_text(package, spec)
        pattern = _block(spec.node)
        if not pattern.search(readme):
            raise SystemExit(f'ftc-params: {PARAMETERS_DOC} has no <!-- params:{spec.node} --> '
                             'block')
        readme = pattern.sub(lambda m, s=spec: m.group(1) + s.markdown_table() + m.group(3),
                             readme)
    out[doc] = readme
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='ftc-params', description=__doc__.split('\n\n')[0])
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument('--check', action='store_true')
    mode.add_argument('--write', action='store_true')
    ap.add_argument('--root', default=os.environ.get('FTC_ROOT', '.'))
    args = ap.parse_args(argv)
    stale = []
    for path, text in expected(Path(args.root)).items():
        current = path.read_text() if path.exists() else None
        if current != text:
            stale.append(path)
            if args.write:
                path.write_text(text)
    if args.check and stale:
        print('ftc-params: not what the specs say (run ftc-params --write): '
              + ', '.join(str(p) for p in stale), file=sys.stderr)
        return 1
    print(f"ftc-params: {len(stale)} file(s) {'rewritten' if args.write else 'differ'}")
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
