"""``comanip view``: a live 3-D view of a running stack, or of a recording, with rerun.

Live, it joins the router as ``comanip record`` does; the Zenoh callback only queues the bytes
(a bounded queue: when the viewer falls behind, the oldest messages are dropped, never the
loop slowed), and a thread logs them through :class:`~comanip.services.viewer.scene.Scene`,
decimated to ``--rate`` messages a second a key. ``comanip view FILE.mcap`` shows a recording
the same way (checked first, as ``comanip replay`` checks it). ``--save FILE.rrd`` writes a
rerun recording instead of opening a viewer; ``--web`` serves rerun's web viewer on localhost.
The safe region, the cone, f_d and the surface come from the stack's settings
(:mod:`~comanip.services.viewer.setup`: the services' ``config/<service>`` live, the run
folder beside a recording, ``--scenario FILE`` for what those do not say).
Needs the ``view`` extra: without rerun-sdk it says which command installs it.
"""

from __future__ import annotations

import argparse
import sys
import urllib.parse
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

if TYPE_CHECKING:
    from ..viewer.scene import Scene
    from ..viewer.setup import StackSetup

HELP: Final = "live 3-D view of the arm, forces and weights (rerun); or of a recording"

EXIT_FAILED: Final = 1
EXIT_NO_RERUN: Final = 2

INSTALL: Final = "pip install -e '.[view]'"
"""What installs rerun-sdk, the viewer (about 650 MB with pyarrow)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``comanip view``."""
    from ._connect import add_connect_arguments

    parser.add_argument("file", nargs="?", type=Path, metavar="FILE.mcap", help="a recording")
    parser.add_argument("--save", type=Path, default=None, metavar="FILE.rrd", help="write .rrd")
    parser.add_argument("--web", action="store_true", help="serve rerun's web viewer locally")
    parser.add_argument("--web-port", type=int, default=9090, metavar="PORT", help="its port")
    parser.add_argument(
        "--grpc-port",
        type=int,
        default=9876,
        metavar="PORT",
        help="the port the web viewer reads the data from (rerun's gRPC server)",
    )
    parser.add_argument(
        "--rate", type=float, default=30.0, metavar="HZ", help="most messages a second a key"
    )
    parser.add_argument(
        "--duration", type=float, default=None, metavar="S", help="live: stop after S seconds"
    )
    parser.add_argument(
        "--scenario",
        type=Path,
        default=None,
        metavar="FILE",
        help="scenario (TOML) for the region, cone, f_d and surface the stack does not say",
    )
    add_connect_arguments(parser)


def _rerun() -> Any:
    try:
        import rerun
    except ImportError:
        return None
    return rerun


def run(args: argparse.Namespace) -> int:
    """Show a recording or the live stack; or save it as .rrd."""
    rr = _rerun()
    if rr is None:
        print(f"comanip view needs rerun-sdk, not installed here: {INSTALL}", file=sys.stderr)
        return EXIT_NO_RERUN
    import rerun.blueprint as rrb

    from comanip.keys import Keys
    from comanip.model import RobotModel
    from comanip.tool import ToolDescription

    from ..viewer.scene import Scene, blueprint

    fallback = _scenario_setup(args.scenario)
    if fallback is None:
        return EXIT_FAILED
    keys = Keys(args.robot)
    rr.init("comanip", spawn=False)
    scene = Scene(rr, RobotModel.from_urdf(ToolDescription.default()), keys, args.rate)
    layout = blueprint(rrb)
    if args.save is not None:
        rr.save(args.save, default_blueprint=layout)
    elif args.web:
        serve = getattr(rr, "serve_relay", None) or rr.serve_grpc  # renamed in rerun-sdk 0.47
        url = serve(grpc_port=args.grpc_port, default_blueprint=layout)
        rr.serve_web_viewer(web_port=args.web_port, open_browser=False, connect_to=url)
        # The viewer's page connects to the data only if told where it is (rerun puts it in
        # the address it opens, and opens none here).
        page = f"http://localhost:{args.web_port}/?url={urllib.parse.quote(url, safe='')}"
        print(f"comanip view: web viewer on {page}", flush=True)
    else:
        rr.spawn(default_blueprint=layout)
    if args.file is not None:
        code = _from_file(args, scene, fallback)
    else:
        code = _live(args, scene, keys, fallback)
    if code == 0 and args.web and args.file is not None:
        _serve_until_signal()
    rr.disconnect()
    shown = sum(scene.logged.values())
    print(
        f"comanip view: {shown} messages shown" + (f", saved to {args.save}" if args.save else "")
    )
    return code


def _scenario_setup(path: Path | None) -> StackSetup | None:
    """The setup of ``--scenario`` (an empty one without it); None if it cannot be read."""
    from comanip.errors import ParameterError
    from comanip.scenario_toml import load_scenario

    from ..viewer.setup import StackSetup, setup_of_scenario

    if path is None:
        return StackSetup()
    try:
        return setup_of_scenario(load_scenario(path), str(path))
    except (OSError, ParameterError) as exc:
        print(f"comanip view: cannot read the scenario {path}: {exc}", file=sys.stderr)
        return None


def _show_setup(scene: Scene, setup: StackSetup) -> None:
    scene.show_setup(setup)
    print(f"comanip view: setup: {setup.describe()}", flush=True)


def _from_file(args: argparse.Namespace, scene: Scene, fallback: StackSetup) -> int:
    from ..recorder.mcap_reader import RecordingError, read_recording
    from ..viewer.setup import setup_of_run_folder

    try:
        recording = read_recording(args.file)
    except RecordingError as exc:
        print(f"comanip view: refused: {exc}", file=sys.stderr)
        return EXIT_FAILED
    _show_setup(scene, setup_of_run_folder(args.file.parent).over(fallback))
    for message in recording.messages:
        scene.log(message.key, message.payload, message.log_time * 1e-9)
    return 0


def _live(args: argparse.Namespace, scene: Scene, keys: Any, fallback: StackSetup) -> int:
    import collections
    import threading

    import zenoh

    from ..runtime import stop_on_signal
    from ..viewer.setup import SETUP_RETRY_S, query_setup
    from ._connect import join_router, router_label

    where = router_label(args)
    pending: collections.deque[tuple[str, bytes, float]] = collections.deque(maxlen=4096)
    ready = threading.Event()
    stop = threading.Event()

    def on_sample(sample: zenoh.Sample) -> None:
        pending.append((str(sample.key_expr), sample.payload.to_bytes(), _now()))
        ready.set()

    with stop_on_signal(stop):
        session = join_router(args, "view", where)
        if session is None:
            return EXIT_FAILED
        with session:
            subscriber: Any = session.declare_subscriber(f"{keys.prefix}/**", on_sample)
            print(f"comanip view: showing {keys.prefix}/** from {where}", flush=True)
            stack = query_setup(session, keys)
            _show_setup(scene, stack.over(fallback))
            asked = _now()
            deadline = None if args.duration is None else _now() + args.duration
            while not stop.is_set() and (deadline is None or _now() < deadline):
                ready.wait(0.1)
                ready.clear()
                while pending:
                    scene.log(*pending.popleft())
                if stack.is_empty() and _now() - asked > SETUP_RETRY_S:
                    # No service answered yet (the view started first): ask again.
                    stack, asked = query_setup(session, keys), _now()
                    if not stack.is_empty():
                        _show_setup(scene, stack.over(fallback))
            subscriber.undeclare()
    return 0


def _serve_until_signal() -> None:
    import threading

    from ..runtime import run_until_signal

    print("comanip view: the recording is shown; Ctrl-C stops the web viewer", flush=True)
    run_until_signal(threading.Event())


def _now() -> float:
    import time

    return time.monotonic()
