"""Per-tick series (link and object poses, scalars) buffered and sent to rerun as columns: one
call per entity and flush instead of one per entity and tick (logging each costs ~0.4 ms)."""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import rerun as rr
from scipy.spatial.transform import Rotation


class ColumnBuffer:
    """Rows of poses and scalars, with their `step` and `sim_time`, until `flush`."""

    def __init__(self, stream: rr.RecordingStream):
        self.stream = stream
        self._poses: dict[tuple[str, ...], list] = defaultdict(list)  # entities -> rows
        self._scalars: dict[str, list] = defaultdict(list)

    def poses(
        self, entities: list[str], step: int, sim_time: float, xpos: np.ndarray, xmat: np.ndarray
    ) -> None:
        """One tick's poses of several entities: positions (N, 3), rotations (N, 3, 3) or (N, 9)."""
        rows = self._poses[tuple(entities)]
        rows.append((step, sim_time, np.array(xpos, float), np.array(xmat, float).reshape(-1, 9)))

    def scalar(self, entity: str, step: int, sim_time: float, value: float) -> None:
        self._scalars[entity].append((step, sim_time, float(value)))

    def __len__(self) -> int:
        return max((len(rows) for rows in self._poses.values()), default=0)

    @staticmethod
    def _times(rows: list) -> list[rr.TimeColumn]:
        return [
            rr.TimeColumn("step", sequence=np.array([r[0] for r in rows], np.int64)),
            rr.TimeColumn("sim_time", duration=np.array([r[1] for r in rows], np.float64)),
        ]

    def flush(self) -> None:
        for entities, rows in self._poses.items():
            times = self._times(rows)
            xpos = np.stack([r[2] for r in rows], axis=1).astype(np.float32)  # (N, T, 3)
            xmat = np.stack([r[3] for r in rows], axis=1).reshape(-1, 3, 3)
            # Quaternions (x, y, z, w): rerun converts an (T, 4) array at once, matrices one by one.
            quats = (
                Rotation.from_matrix(xmat)
                .as_quat()
                .astype(np.float32)
                .reshape(len(entities), -1, 4)
            )
            for k, entity in enumerate(entities):
                columns = rr.Transform3D.columns(translation=xpos[k], quaternion=quats[k])
                self.stream.send_columns(entity, indexes=times, columns=columns)
        for entity, rows in self._scalars.items():
            columns = rr.Scalars.columns(scalars=np.array([r[2] for r in rows]))
            self.stream.send_columns(entity, indexes=self._times(rows), columns=columns)
        self._poses.clear()
        self._scalars.clear()
