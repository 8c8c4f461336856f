"""A radio network: nodes with positions, their MACs, the medium, and every frame's fate.

This is the piece a simulator wires in: ``send(source, payload, destination)``
puts an application frame on its way; ``on_receive(node, payload, source,
rssi_dbm, t_s)`` hands received frames back. It knows positions only through
the callables it is given, and imports nothing of the simulator.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import simpy

from radio import mac_compiled
from radio.config import RadioConfig
from radio.links import Shadowing
from radio.mac import BROADCAST, Mac
from radio.medium import Frame, Medium
from radio.reference_medium import ReferenceMedium

MEDIUMS = {"array": Medium, "reference": ReferenceMedium}

BULK_FATES = ("busy", "collision", "noise", "received", "host_drop")
"""The fates the network counts in bulk, by receiver (``NodeCounters.bulk``)."""

MAC_LOOPS = ("processes", "compiled")
"""``processes``: a SimPy process per node (``radio.mac``); ``compiled``: every node's MAC and the medium in one
numba event loop (``radio.mac_compiled``: the same fates, copies and draws, broadcasts only; a unicast ``send``
is an error) where the medium's compiled kernels run and nothing is logged, without board offsets or fading
(elsewhere the processes run)."""

MESSAGE_COLUMNS = ("t_s", "frame", "attempt", "kind", "source", "destination", "receiver", "payload_bytes",
                   "fate", "rssi_dbm", "sinr_db")


class PayloadTooLarge(ValueError):
    pass


@dataclass
class NodeCounters:
    sent: int = 0
    """Application frames handed to the radio."""
    counted: Counter = field(default_factory=Counter)
    """Fates counted one by one (see ``fates``)."""
    row: int = 0
    bulk: dict[str, np.ndarray] = field(default_factory=dict)
    """The network's counts of data frames' fates at receivers counted in bulk, by fate, a row per node."""

    @property
    def fates(self) -> Counter:
        """Fates of frames at this node as receiver, and sender-side fates of its own frames."""
        out = Counter(self.counted)
        for fate, counts in self.bulk.items():
            if counts[self.row]:
                out[fate] += int(counts[self.row])
        return out

    @property
    def received(self) -> int:
        """Data frames delivered to the host (duplicates excluded)."""
        return self.fates["received"]


class RadioNetwork:
    def __init__(self, env: simpy.Environment, config: RadioConfig, stream: Callable[[str], np.random.Generator],
                 record: bool = False, medium: str = "array", mac_loop: str = "processes") -> None:
        """``stream(name)`` returns the named random generator (the kernel's ``Streams.get``); ``medium``:
        ``array`` (``radio.medium.Medium``) or ``reference`` (the same model receiver by receiver);
        ``mac_loop``: how the MACs run, not what they model (``MAC_LOOPS``)."""
        if mac_loop not in MAC_LOOPS:
            raise ValueError(f"mac_loop must be one of {', '.join(MAC_LOOPS)}; got {mac_loop!r}")
        self.env, self.config, self.stream = env, config, stream
        link_seed = int(stream("radio/shadowing").integers(0, 2**63))
        self.shadowing = Shadowing(link_seed, config.shadowing_sigma_db, config.shadowing_symmetric,
                                   config.board_sigma_db)
        self.medium = MEDIUMS[medium](env, config, self.shadowing, stream("radio/errors"), stream("radio/fading"),
                                      self._on_medium_fate, self._on_frame, self._on_medium_fates, self._on_frames)
        self.medium.ordered = record  # every fate logged, in order; else counted in bulk
        self._bulk_counts = np.zeros((len(BULK_FATES), 8), np.int64)
        """The counts of ``_bulk``, a row per fate (``BULK_FATES``), a column per medium row: the compiled MAC
        loop adds its losses here."""
        self._bulk: dict[str, np.ndarray] = dict(zip(BULK_FATES, self._bulk_counts, strict=True))
        self._host_rows: tuple[np.ndarray, np.ndarray, bool] | None = None

        self.host = stream("radio/host")
        self.macs: dict[int, Mac] = {}
        self.counters: dict[int, NodeCounters] = {}
        self.node_config: dict[int, RadioConfig] = {}
        self.on_receive: Callable[[int, bytes, int, float, float], None] = lambda *frame: None
        self.bulk_receiver: tuple[Callable, Callable[[np.ndarray, bytes, int, np.ndarray, float], None]] | None = None
        """(``on_receive``, ``receive_many(nodes, payload, source, rssi_dbm, t_s)``): a broadcast's intact
        copies go to ``receive_many`` in one call, while ``on_receive`` is still the first."""
        self.frames_receiver: Callable[[np.ndarray, np.ndarray, list[bytes], np.ndarray, np.ndarray, np.ndarray],
                                       None] | None = None
        """``receive_frames(nodes, sizes, payloads, sources, rssi_dbm, t_s)``: many broadcasts' intact copies in
        one call, ``sizes[k]`` of them for frame k, where ``receive_many`` would take each frame's (the compiled
        MAC loop hands a run's over so)."""
        self.receive_listeners: list[Callable[[int, bytes, int, float, float], None]] = []
        """Called like ``on_receive`` with every frame handed to a host, after it: what a scenario counts
        (the lamp's tracker packets) listens here rather than wrapping the network."""
        self.send_listeners: list[Callable[[int, bytes, int], None]] = []
        """Called with ``(source, payload, destination)`` of every frame handed to ``send``, first."""
        self.record = record
        self.messages: list[tuple] = []
        self.fates: Counter = Counter()
        self._frame_ids = 0
        self._seq: Counter = Counter()
        self.enabled: dict[int, bool] = {}
        self.loop: mac_compiled.CompiledMacs | None = None
        """Every node's MAC in one compiled event loop (``mac_loop="compiled"``, where ``mac_compiled.applies``);
        None: a SimPy process per node (``macs``)."""
        if mac_loop == "compiled" and mac_compiled.applies(self):
            self.loop = mac_compiled.CompiledMacs(self)

    def add_node(self, node_id: int, position: Callable[[], tuple[float, float, float]] | tuple[float, float, float],
                 config: RadioConfig | None = None, in_table: bool = False) -> None:
        """Add a node; ``config`` overrides the network's settings for this node (power, host drops);
        ``in_table``: its position is also row ``node_id`` of the position table (``use_position_table``)."""
        cfg = config or self.config
        where = position if callable(position) else (lambda p=tuple(position): p)
        self.medium.add_node(node_id, where, cfg.tx_power_dbm, in_table, cfg.tx_gain_db, cfg.rx_gain_db)
        self.node_config[node_id] = cfg
        row = self.medium.row_of[node_id]
        if row >= self._bulk_counts.shape[1]:
            self._bulk_counts = np.concatenate([self._bulk_counts, np.zeros_like(self._bulk_counts)], axis=1)
            self._bulk.update(zip(BULK_FATES, self._bulk_counts, strict=True))
        self.counters[node_id] = NodeCounters(row=row, bulk=self._bulk)
        self._host_rows = None
        self.enabled[node_id] = True
        backoff = self.stream(f"radio/backoff/{node_id}")
        if self.loop is not None:
            self.loop.add_node(backoff)
            return
        self.macs[node_id] = Mac(self.env, self.medium, node_id, cfg, backoff, self._on_sender_fate)

    def use_position_table(self, table: Callable[[], np.ndarray]) -> None:
        """``table()``: an (N, 3) array whose row i is node i's position now (``Medium.use_position_table``)."""
        self.medium.use_position_table(table)

    def set_enabled(self, node_id: int, enabled: bool) -> None:
        """A switched-off node neither sends nor receives (its queue is flushed)."""
        self.enabled[node_id] = enabled
        self._host_rows = None
        if not enabled:
            if self.loop is not None:
                self.loop.clear(node_id)
            else:
                self.macs[node_id].queue.clear()

    def payload_limit_bytes(self, node_id: int) -> int:
        """The largest payload ``send`` takes from ``node_id`` (a larger one raises ``PayloadTooLarge``)."""
        return (self.node_config.get(node_id) or self.config).payload_limit_bytes

    def send(self, source: int, payload: bytes, destination: int = BROADCAST) -> None:
        for listener in self.send_listeners:
            listener(source, payload, destination)
        frame = self._framed(source, payload, destination)
        if frame is None:
            return
        if self.loop is not None:
            if not self.loop.enqueue(frame):
                self._on_sender_fate(frame, -1, "host_drop")
            return
        self.macs[source].enqueue(frame)

    def send_many(self, sources: Sequence[int], payloads: Sequence[bytes], destinations: Sequence[int]) -> None:
        """``send`` of each frame in turn (a population's tick): the same frames, draws and counts, and with the
        compiled MAC loop one call fills every queue."""
        if self.loop is None or self.send_listeners or not mac_compiled.queue_in_one_call:
            for source, payload, destination in zip(sources, payloads, destinations, strict=True):
                self.send(source, payload, destination)
            return
        frames = []
        try:
            for source, payload, destination in zip(sources, payloads, destinations, strict=True):
                frame = self._framed(source, payload, destination)
                if frame is not None:
                    frames.append(frame)
        finally:  # (what came before a refused payload is sent, as ``send`` by ``send`` would)
            for frame, queued in zip(frames, self.loop.enqueue_many(frames), strict=True):
                if not queued:
                    self._on_sender_fate(frame, -1, "host_drop")

    def _framed(self, source: int, payload: bytes, destination: int) -> Frame | None:
        """``payload`` checked, numbered and counted as ``source``'s next frame; None: not for its MAC (the
        node is off, or its host dropped it)."""
        cfg = self.node_config[source]
        size = len(payload)
        if size > cfg.payload_limit_bytes:
            raise PayloadTooLarge(f"payload of {size} bytes from node {source} exceeds the radio's limit of "
                                  f"{cfg.payload_limit_bytes} bytes (radio.payload_limit_bytes)")
        if self.loop is not None and destination != BROADCAST:
            raise ValueError(f"node {source} sent a unicast frame, but mac_loop = 'compiled' sends broadcasts only; "
                             "use mac_loop = 'processes' for unicast (ACKs and retries)")
        if not self.enabled[source]:
            return None
        self._seq[source] += 1
        frame = Frame(self._frame_ids, source, destination, bytes(payload), seq=self._seq[source] & 0xFF)
        self._frame_ids += 1
        self.counters[source].sent += 1
        if cfg.tx_host_drop_prob and self.host.random() < cfg.tx_host_drop_prob:
            self._on_sender_fate(frame, -1, "host_drop")
            return None
        return frame

    # --- bookkeeping ---------------------------------------------------------------
    def _log(self, frame: Frame, receiver: int, fate: str, rssi_dbm: float | None, sinr_db: float | None) -> None:
        self.fates[(frame.kind, fate)] += 1
        if self.record:
            self.messages.append((round(self.env.now, 7), frame.frame_id, frame.attempt, frame.kind, frame.source,
                                  frame.destination, "" if receiver < 0 else receiver, len(frame.payload), fate,
                                  "" if rssi_dbm is None else rssi_dbm,
                                  "" if sinr_db is None else round(sinr_db, 3)))

    def _on_sender_fate(self, frame: Frame, receiver: int, fate: str) -> None:
        self.counters[frame.source].counted[fate] += 1
        self._log(frame, receiver, fate, None, None)

    def _on_medium_fate(self, frame: Frame, receiver: int, fate: str, rssi_dbm: float, sinr_db: float) -> None:
        """A frame lost on the air at ``receiver`` (noise, collision, busy)."""
        if frame.destination in (BROADCAST, receiver):  # only addressed receivers have a fate
            if frame.kind == "data":
                self.counters[receiver].counted[fate] += 1
            self._log(frame, receiver, fate, rssi_dbm, sinr_db)

    def _on_medium_fates(self, frame: Frame, rows: np.ndarray, fate: str) -> None:
        """A frame lost on the air at many receivers (their medium rows), counted in bulk (not logged: the
        medium calls ``_on_medium_fate`` one by one while messages are recorded)."""
        if frame.destination != BROADCAST:
            rows = rows[rows == self.medium.row_of.get(frame.destination, -1)]
            if not len(rows):
                return
        self.fates[(frame.kind, fate)] += len(rows)
        if frame.kind == "data":
            self._bulk[fate][rows] += 1

    def _on_frames(self, frame: Frame, rows: np.ndarray, rssi_dbm: np.ndarray, sinr_db: np.ndarray,
                   t_s: float | None = None) -> None:
        """``frame`` arrived intact at many receivers (medium rows, in order) at ``t_s`` (None: now):
        ``_on_frame`` for each, in bulk for a broadcast data frame (the medium calls this only while nothing
        is logged)."""
        if frame.kind != "data" or frame.destination != BROADCAST:
            ids = self.medium.node_ids()[rows].tolist()
            for receiver, rssi, sinr in zip(ids, rssi_dbm.tolist(), sinr_db.tolist(), strict=True):
                self._on_frame(receiver, frame, rssi, sinr)
            return
        enabled, drop_prob, every = self._host_flags()
        if every:  # every node switched on and no host drops: each copy is received (a field's usual case)
            self._bulk["received"][rows] += 1
            self.fates[(frame.kind, "received")] += len(rows)
        else:
            enabled, drop_prob = enabled[rows], drop_prob[rows]
            dropped = ~enabled
            drawing = enabled & (drop_prob > 0)
            if drawing.any():  # one host draw per enabled receiver with drops, in order, as one by one
                draws = self.host.random(int(drawing.sum()))
                dropped[drawing] = draws < drop_prob[drawing]
            delivered = ~dropped
            for fate, which in (("host_drop", dropped), ("received", delivered)):
                if which.any():
                    self._bulk[fate][rows[which]] += 1
                    self.fates[(frame.kind, fate)] += int(which.sum())
            if not delivered.any():
                return
            rows, rssi_dbm = rows[delivered], rssi_dbm[delivered]  # the copies handed to hosts, in order
        on_receive = self.on_receive  # whoever set it last: always through it
        now = self.env.now if t_s is None else t_s
        listeners = self.receive_listeners
        nodes = self.medium.node_ids()[rows]
        if self.bulk_receiver is not None and self.bulk_receiver[0] == on_receive:
            self.bulk_receiver[1](nodes, frame.payload, frame.source, rssi_dbm, now)
            if listeners:
                for node, rssi in zip(nodes.tolist(), rssi_dbm.tolist(), strict=True):
                    for listener in listeners:
                        listener(node, frame.payload, frame.source, float(rssi), now)
            return
        for node, rssi in zip(nodes.tolist(), rssi_dbm.tolist(), strict=True):
            on_receive(node, frame.payload, frame.source, float(rssi), now)
            for listener in listeners:
                listener(node, frame.payload, frame.source, float(rssi), now)

    def _direct_receiver(self) -> Callable[[np.ndarray, bytes, int, np.ndarray, float], None] | None:
        """``bulk_receiver``'s ``receive_many`` where a broadcast data frame's intact copies go to it as they
        are (``_on_frames``'s usual case: every node switched on, no host drops after reception, nothing
        listening, and it is the receiver in use); else None."""
        if self.receive_listeners or self.bulk_receiver is None or self.bulk_receiver[0] != self.on_receive:
            return None
        return self.bulk_receiver[1] if self._host_flags()[2] else None

    def _host_flags(self) -> tuple[np.ndarray, np.ndarray, bool]:
        """Per medium row: whether the node is switched on, and its host's drop probability after reception;
        and whether every node is on without drops (kept until a node is added or switched)."""
        if self._host_rows is None:
            ids = self.medium.node_ids().tolist()
            enabled = np.array([self.enabled[i] for i in ids], bool)
            drop_prob = np.array([self.node_config[i].rx_host_drop_prob for i in ids], float)
            self._host_rows = (enabled, drop_prob, bool(enabled.all() and not drop_prob.any()))
        return self._host_rows

    def _on_frame(self, receiver: int, frame: Frame, rssi_dbm: float, sinr_db: float) -> None:
        """``frame`` arrived intact at ``receiver``'s radio: decide its final fate there."""
        if frame.destination not in (BROADCAST, receiver):
            return  # overheard unicast: the radio's address filter drops it
        mac = self.macs[receiver]
        if not self.enabled[receiver]:
            self._final(frame, receiver, "host_drop", rssi_dbm, sinr_db)
            return
        if frame.kind == "ack":
            mac.ack_arrived(frame.seq)
            self._log(frame, receiver, "received", rssi_dbm, sinr_db)
            return
        if frame.destination == receiver:
            mac.send_ack(frame)
            if mac.seen.get(frame.source) == frame.seq:
                self._final(frame, receiver, "duplicate", rssi_dbm, sinr_db)
                return
            mac.seen[frame.source] = frame.seq
        cfg = self.node_config[receiver]
        if cfg.rx_host_drop_prob and self.host.random() < cfg.rx_host_drop_prob:
            self._final(frame, receiver, "host_drop", rssi_dbm, sinr_db)
            return
        self._final(frame, receiver, "received", rssi_dbm, sinr_db)
        self.on_receive(receiver, frame.payload, frame.source, float(rssi_dbm), self.env.now)
        for listener in self.receive_listeners:
            listener(receiver, frame.payload, frame.source, float(rssi_dbm), self.env.now)

    def _final(self, frame: Frame, receiver: int, fate: str, rssi_dbm: float, sinr_db: float) -> None:
        self.counters[receiver].counted[fate] += 1
        self._log(frame, receiver, fate, rssi_dbm, sinr_db)
