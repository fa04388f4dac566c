"""The controller's listening on the command key before it arms, in either deployment."""

from __future__ import annotations

import time

import zenoh

from ..runtime.component_process import Deliver
from ..runtime.node import Node
from .component import ControllerComponent


class ForeignCommands:
    """Listens on the command key until the controller arms: while it is not armed, anything
    there is another publisher's (this controller sends nothing), and the arming gate waits
    for quiet. Not decoded, so that listening costs little (even a flood of payloads that would
    not decode keeps it from arming: fails safe). Once armed the commands there are its own,
    and the listener goes, so a flood on the key costs the controller nothing."""

    def __init__(self, session: zenoh.Session, node: Node, component: ControllerComponent) -> None:
        self._session, self._node, self._component = session, node, component
        self._listener: zenoh.Subscriber[None] | None = None

    def start(self, deliver: Deliver | None = None) -> None:
        """Listen (``deliver``: unused, the component is told directly)."""
        del deliver

        def on_command(sample: zenoh.Sample) -> None:
            t_receive = time.monotonic()
            del sample
            with self._node.lock:
                self._component.foreign_command(t_receive)

        key = self._node.keys.joint_velocity_cmd
        self._listener = self._session.declare_subscriber(key, on_command)

    def poll(self) -> None:
        """Stop listening once the controller is armed."""
        if self._component.armed:
            self.close()

    def close(self) -> None:
        listener, self._listener = self._listener, None
        if listener is not None:
            listener.undeclare()  # type: ignore[no-untyped-call]
