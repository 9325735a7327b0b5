"""``densort live --foxglove``: the engine's status as a live Foxglove WebSocket
stream (foxglove-sdk), with the arm's URDF (docs/dashboard.md).

The topics and JSON schemas are those of ``densort convert`` (densort.export),
so a layout made on a recorded MCAP file works live and back. Every verified
status of the followed engine instance is forwarded (1 kHz: plots in Foxglove
show every cycle); /tf at every `tf_every`-th status (100 Hz); the URDF on
/robot_description once a second, so a viewer that connects late gets it.

The stream is view-only: the server advertises no client publishing and no
services, so nothing that connects to it can command the engine. It binds to
127.0.0.1 by default. Work happens on a thread of its own, off the client's
receive thread, and only for topics that have a subscriber.
"""

from __future__ import annotations

import queue
import threading
import time
from typing import Any, Dict

from densort.errors import ConfigError


class FoxgloveBridge:
    def __init__(
        self,
        url=None,
        key=None,
        insecure: bool = False,
        host: str = "127.0.0.1",
        port: int = 8766,
        tf_every: int = 10,
        timeout: float = 5.0,
    ):
        import foxglove

        from densort.link.client import Client
        from densort.link.export import SCHEMAS, TOPICS, StatusEncoder, _dump
        from densort.model.kinematics import viewer_urdf

        if tf_every < 1:
            raise ConfigError(f"--tf-every {tf_every}: expected at least 1")
        self.tf_every = tf_every
        self.enc = StatusEncoder()
        self.urdf = viewer_urdf(self.enc.chain)
        self._dump = _dump
        self.ctx = foxglove.Context()
        self.channels: Dict[str, Any] = {
            topic: foxglove.Channel(
                topic,
                message_encoding="json",
                context=self.ctx,
                schema=foxglove.Schema(name=name, encoding="jsonschema", data=_dump(SCHEMAS[name])),
            )
            for topic, name in TOPICS.items()
        }
        self.server = foxglove.start_server(name="densort", host=host, port=port, context=self.ctx)
        self.port = self.server.port
        self.host = host
        self.queue: queue.SimpleQueue = queue.SimpleQueue()
        self.forwarded = 0
        self.dropped = 0  # statuses the worker could not keep up with (the queue holds 10 s)
        self.client = Client(url, key=key, insecure=insecure, timeout=timeout)
        self.client.add_listener(self._take)
        self._running = True
        self._n = 0
        self._thread = threading.Thread(target=self._loop, name="densort-foxglove", daemon=True)
        self._thread.start()

    def _take(self, kind, msg):
        if self.queue.qsize() < 10_000:
            self.queue.put((kind, msg))
        else:
            self.dropped += 1

    def _log(self, topic: str, d: dict, log_ns: int) -> None:
        ch = self.channels[topic]
        if ch.has_sinks():
            ch.log(self._dump(d), log_time=log_ns)

    def _loop(self):
        last_urdf = 0.0
        while self._running:
            now = time.monotonic()
            if now - last_urdf >= 1.0:
                self._log("/robot_description", {"data": self.urdf}, time.time_ns())
                last_urdf = now
            try:
                kind, m = self.queue.get(timeout=0.2)
            except queue.Empty:
                continue
            log_ns = max(0, int(m.utime)) * 1000
            if kind == "timing":
                self._log("/densort/timing", self.enc.timing(m), log_ns)
                continue
            for topic, d in self.enc.status_messages(m, with_tf=self._n % self.tf_every == 0):
                self._log(topic, d, log_ns)
            self._n += 1
            self.forwarded += 1

    def close(self):
        self._running = False
        self._thread.join(timeout=1.0)
        self.client.close()
        self.server.stop()
