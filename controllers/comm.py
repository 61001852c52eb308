"""Communication channels between agents (implement ``controllers.protocol.CommChannel``).

``IdealChannel``: every message is delivered instantly to every other vessel; ``receive``
returns the newest message (largest stamp not after t) per sender, never the receiver's own.
Delay / loss channels added later keep the same interface.
"""

from __future__ import annotations

from controllers.protocol import Message


class IdealChannel:
    """No delay, no loss: the newest message of every sender is available at once."""

    def __init__(self) -> None:
        self._latest: dict[str, Message] = {}

    def reset(self) -> None:
        self._latest.clear()

    def send(self, msg: Message, t: float) -> None:
        old = self._latest.get(msg.vessel_id)
        if old is None or msg.stamp >= old.stamp:
            self._latest[msg.vessel_id] = msg

    def receive(self, vessel_id: str, t: float) -> list[Message]:
        return [m for sid, m in sorted(self._latest.items())
                if sid != vessel_id and m.stamp <= t + 1e-9]
