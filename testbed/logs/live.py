"""Live view: a run streamed to the Foxglove app over foxglove-sdk's WebSocket server
(protocol ``foxglove.websocket.v1``) while it runs.

Design: the server has its own :class:`foxglove.Context`, and the run's MCAP log
(:class:`testbed.logs.run_log.RunLog`) mirrors every channel into it (``attach_live``): each
topic is built by the same :func:`testbed.logs.run_log.make_channel` in both contexts, and
each message is logged to both, so the live view carries exactly the MCAP's topics, schemas
and messages. A context of its own (rather than adding the server to the log's context) is
what lets the static scene (map and hulls, logged once at t = 0) be sent again to a client
that subscribes later, without writing it into the MCAP a second time: the MCAP stays the
same with and without a live view, and does not depend on when someone connected.

With no client subscribed a log call on the server's channels returns without sending
anything, and pacing is the only wait the live view adds (none with ``pace = 0``).

Security: the server binds 127.0.0.1 unless told otherwise; anyone who can reach the port
can read the run (the protocol has no authentication). To watch from another machine,
prefer an SSH tunnel (``ssh -L 8765:localhost:8765 host``) over ``--host 0.0.0.0``.
"""

from __future__ import annotations

import threading
import time

import foxglove
from foxglove.websocket import Capability

from testbed.logs.run_log import make_channel, sim_time_to_ns
from testbed.sim.observers import Observer

__all__ = ["LiveServer", "LiveObserver", "DEFAULT_HOST", "DEFAULT_PORT", "LiveServerError"]

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
#: per-vessel channels advertised as soon as the server starts (the rest appear with their
#: first message): a client can subscribe before the run has begun
VESSEL_CHANNELS = (("state", "testbed.VesselState"), ("thrust", "testbed.Thrust"),
                   ("thrust_applied", "testbed.ThrustApplied"), ("plan", "scene"),
                   ("reference", "testbed.Reference"), ("error", "testbed.TrackingError"))


class LiveServerError(RuntimeError):
    """The server could not start (port in use, bad host)."""


class _Listener:
    """foxglove.websocket.ServerListener: counts subscriptions and notes when the static
    scene has to be sent again (called on the server's thread)."""

    def __init__(self, server: "LiveServer") -> None:
        self._server = server

    def on_subscribe(self, client, channel) -> None:
        with self._server._lock:
            self._server._subscriptions += 1
            if channel.topic == "/scene/map":
                self._server._resend_static = True

    def on_unsubscribe(self, client, channel) -> None:
        with self._server._lock:
            self._server._subscriptions = max(0, self._server._subscriptions - 1)


class LiveServer:
    """The WebSocket server of one live run. Started on construction; :meth:`close` stops it
    (idempotent). ``port=0`` picks a free port (:attr:`port` tells which)."""

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, *, name: str = "roboat-testbed") -> None:
        self.context = foxglove.Context()
        self._lock = threading.Lock()
        self._subscriptions = 0
        self._resend_static = False
        self._channels: dict[str, tuple[str, object]] = {}
        self.host = host
        try:
            self._server = foxglove.start_server(name=name, host=host, port=port, context=self.context,
                                                 server_listener=_Listener(self),
                                                 capabilities=[Capability.Time])
        except Exception as exc:          # the SDK raises its own error types
            raise LiveServerError(f"cannot start the live server on {host}:{port}: {exc}") from exc
        self.port = int(self._server.port)
        self._closed = False

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    def app_url(self) -> str | None:
        """A Foxglove web-app link that opens this server as a data source."""
        try:
            return self._server.app_url()
        except Exception:  # noqa: BLE001 - a convenience only
            return None

    @property
    def subscriptions(self) -> int:
        with self._lock:
            return self._subscriptions

    def channel(self, topic: str, kind: str):
        """The server's channel of ``topic`` (built by :func:`make_channel` on first use)."""
        entry = self._channels.get(topic)
        if entry is None:
            entry = (kind, make_channel(self.context, topic, kind))
            self._channels[topic] = entry
        elif entry[0] != kind:
            raise ValueError(f"{topic}: advertised as {entry[0]}, logged as {kind}")
        return entry[1]

    def advertise(self, vessels) -> None:
        """Create the channels every run has (for these vessels) before the run starts, so
        that a client can subscribe to them early."""
        for topic, kind in (("/tf", "tf"), ("/scene/map", "scene"), ("/events", "log"), ("/kpis", "testbed.Kpis")):
            self.channel(topic, kind)
        for v in vessels:
            for suffix, kind in VESSEL_CHANNELS:
                self.channel(f"/{v}/{suffix}", kind)

    def take_resend_static(self) -> bool:
        """True once after a client subscribed to /scene/map."""
        with self._lock:
            flag, self._resend_static = self._resend_static, False
            return flag

    def broadcast_time(self, t: float) -> None:
        if not self._closed:
            self._server.broadcast_time(sim_time_to_ns(t))

    def close(self, linger: float = 0.5) -> None:
        """Stop the server; with a client subscribed, first wait ``linger`` seconds so that
        the last messages (the KPIs) reach it."""
        if self._closed:
            return
        self._closed = True
        try:
            if linger > 0 and self.subscriptions:
                time.sleep(linger)
        finally:
            try:
                self._server.stop()
            finally:
                for _, ch in self._channels.values():
                    try:
                        ch.close()
                    except Exception:  # noqa: BLE001 - best effort
                        pass

    def __enter__(self) -> "LiveServer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class LiveObserver(Observer):
    """Streams a run to ``server`` by attaching it to the run's MCAP log (the
    :class:`~testbed.logs.observer.McapObserver` among the simulation's observers, which
    must come before this one), tells clients the simulated time, and paces the run:
    ``pace`` simulated seconds per wall-clock second (0: as fast as possible). A pacing
    wait lasts at most until the end of the current control period's wall-clock slot, so
    an interrupt (the runner's SIGINT/SIGTERM handling) is honoured at the next control
    instant. Observes only: nothing of the run changes."""

    def __init__(self, server: LiveServer, pace: float = 1.0) -> None:
        if not pace >= 0:
            raise ValueError(f"pace {pace}: must be >= 0 (0 = as fast as possible)")
        self.server = server
        self.pace = float(pace)
        self._log = None
        self._t0 = 0.0

    def on_start(self, sim) -> None:
        from testbed.logs.observer import McapObserver

        mcap = [ob for ob in sim.observers if isinstance(ob, McapObserver)]
        if not mcap or mcap[0].log is None:
            raise RuntimeError("the live view streams the run's MCAP log: attach an McapObserver "
                               "before the LiveObserver (outputs.mcap must be on)")
        self._log = mcap[0].log
        self._log.attach_live(self.server)
        self._t0 = time.perf_counter()

    def on_record(self, sim, t: float) -> None:
        if self.server.take_resend_static():
            self._log.resend_static(t)

    def on_period_end(self, sim, t: float) -> None:
        self.server.broadcast_time(t)
        if self.pace > 0:
            target = self._t0 + t / self.pace
            while True:
                left = target - time.perf_counter()
                if left <= 0:
                    break
                time.sleep(min(left, 0.05))
