"""Fast full-grid frames for DoorMultiKey, pixel-identical to minigrid's own render.

Every tile comes from minigrid's `Grid.render_tile`, rendered once and cached as uint8.
A frame is then one numpy gather over a grid of tile ids, and a batch of states is rendered
in one call. This replaces `RGBImgObsWrapper` (a Python loop over cells per frame) plus a
resize, and lets replay buffers keep compact states instead of frames.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from minigrid.core.grid import Grid
from minigrid.core.world_object import Door, Goal, Key, Wall, WorldObj

from hypcli.envs.layout import DOOR_CLOSED, DOOR_LOCKED, DOOR_OPEN, KEY_COLORS, Layout


def _tile(obj: WorldObj | None, agent_dir: int | None, tile_size: int) -> np.ndarray:
    """One tile as CHW uint8 (minigrid may hand back float64 on a first, uncached call)."""
    img = Grid.render_tile(obj, agent_dir=agent_dir, highlight=False, tile_size=tile_size)
    return np.ascontiguousarray(np.asarray(img, dtype=np.uint8).transpose(2, 0, 1))


def _door(state: int) -> Door:
    return Door("red", is_open=state == DOOR_OPEN, is_locked=state == DOOR_LOCKED)


class LayoutRenderer:
    """Renders compact states of one layout to (3, obs_size, obs_size) uint8 frames."""

    def __init__(self, layout: Layout, tile_size: int = 10, obs_size: int = 84) -> None:
        px = layout.size * tile_size
        if obs_size < px:
            raise ValueError(f"obs_size {obs_size} is smaller than the {px}px grid render")
        self.layout, self.tile_size, self.obs_size = layout, tile_size, obs_size
        self.pad = (obs_size - px) // 2
        underlays: list[WorldObj | None] = [None, Goal(), _door(DOOR_OPEN)]
        objects: list[WorldObj | None] = [
            *underlays, Wall(), _door(DOOR_CLOSED), _door(DOOR_LOCKED), *(Key(c) for c in KEY_COLORS)]
        tiles = [_tile(obj, None, tile_size) for obj in objects]
        self.empty, self.goal, self.door_open, self.wall, self.door_closed, self.door_locked = range(6)
        self.key_tiles = np.array([6, 7, 8])
        self.door_tiles = np.array([self.door_open, self.door_closed, self.door_locked])
        # agent_lut[underlay tile, direction] -> tile of the agent standing on it
        self.agent_lut = np.full((len(objects), 4), -1, dtype=np.int64)
        for under_id, under in enumerate(underlays):
            for direction in range(4):
                self.agent_lut[under_id, direction] = len(tiles)
                tiles.append(_tile(under, direction, tile_size))
        self.tiles = np.stack(tiles)
        self.frame_base = np.zeros((3, obs_size, obs_size), dtype=np.uint8)
        size, ts, pad = layout.size, tile_size, self.pad
        self.base_ids = np.empty((size, size), dtype=np.int64)  # the static layout's tile ids
        for y in range(size):
            for x in range(size):
                wall = x in (0, size - 1) or y in (0, size - 1) or x == layout.wall_x
                tile = self.wall if wall else (self.goal if (x, y) == layout.goal else self.empty)
                self.base_ids[y, x] = tile
                self.frame_base[:, pad + y * ts:pad + (y + 1) * ts, pad + x * ts:pad + (x + 1) * ts] = \
                    self.tiles[tile]
        side = obs_size
        self._frame_size = 3 * side * side
        # flat offsets of one tile's pixels inside a frame, channel-major like the frame
        ch, ty, tx = np.meshgrid(np.arange(3), np.arange(ts), np.arange(ts), indexing="ij")
        self._tile_offsets = (ch * side * side + ty * side + tx).reshape(-1)
        self._flat_tiles = self.tiles.reshape(len(self.tiles), -1)

    def _paint(self, out: np.ndarray, rows: np.ndarray, x: np.ndarray, y: np.ndarray,
               tiles: np.ndarray) -> None:
        """Paint tile `tiles[i]` at grid cell (x[i], y[i]) of frame `out[rows[i]]`, all at once."""
        ts, pad, side = self.tile_size, self.pad, self.obs_size
        corner = rows * self._frame_size + (pad + y * ts) * side + pad + x * ts
        out.reshape(-1)[corner[:, None] + self._tile_offsets] = self._flat_tiles[tiles]

    def _changes(self, states: np.ndarray) -> Iterator[tuple[np.ndarray, ...]]:
        """What states change on the static layout, in painting order (the door, the keys on
        the floor, the agent): (rows, x, y, tile ids), one cell per row."""
        n = len(states)
        rows = np.arange(n)
        dx, dy = self.layout.door
        door = states[:, 4]
        yield rows, np.full(n, dx), np.full(n, dy), self.door_tiles[door]
        for color in range(len(KEY_COLORS)):
            kx, ky = states[:, 5 + 2 * color], states[:, 6 + 2 * color]
            on_floor = kx >= 0
            yield rows[on_floor], kx[on_floor], ky[on_floor], np.full(int(on_floor.sum()), self.key_tiles[color])
        ax, ay, adir = states[:, 0], states[:, 1], states[:, 2]
        gx, gy = self.layout.goal
        under = np.where((ax == gx) & (ay == gy), self.goal, self.empty)
        in_door = (ax == dx) & (ay == dy)
        if (in_door & (door != DOOR_OPEN)).any():
            raise ValueError("a state puts the agent inside a closed door")
        under = np.where(in_door, self.door_open, under)
        yield rows, ax, ay, self.agent_lut[under, adir]

    def _state_changes(self, state: np.ndarray) -> list[tuple[int, int, int]]:
        """`_changes` for one state, as (x, y, tile id) Python ints in the same painting order:
        the env, the controller and the classifiers render one state at a time, where numpy's
        per-call overhead is most of the cost of the batch path."""
        ax, ay, adir, _, door, *keys = state.tolist()
        dx, dy = self.layout.door
        cells = [(dx, dy, int(self.door_tiles[door]))]
        for color in range(len(KEY_COLORS)):
            kx, ky = keys[2 * color], keys[2 * color + 1]
            if kx >= 0:
                cells.append((kx, ky, int(self.key_tiles[color])))
        under = self.goal if (ax, ay) == self.layout.goal else self.empty
        if (ax, ay) == (dx, dy):
            if door != DOOR_OPEN:
                raise ValueError("a state puts the agent inside a closed door")
            under = self.door_open
        cells.append((ax, ay, int(self.agent_lut[under, adir])))
        return cells

    def render(self, states: np.ndarray) -> np.ndarray:
        """Frames for (N, STATE_SIZE) states: (N, 3, obs_size, obs_size) uint8.

        Starts from the layout's static frame (walls, floor, goal) and paints the cells that
        a state changes: the door, the keys on the floor and the agent.
        """
        states = np.atleast_2d(np.asarray(states, dtype=np.int64))
        if len(states) == 1:
            frame = self.frame_base.copy()
            ts, pad = self.tile_size, self.pad
            for x, y, tile in self._state_changes(states[0]):
                frame[:, pad + y * ts:pad + (y + 1) * ts, pad + x * ts:pad + (x + 1) * ts] = self.tiles[tile]
            return frame[None]
        out = np.empty((len(states), 3, self.obs_size, self.obs_size), dtype=np.uint8)
        out[:] = self.frame_base
        for rows, x, y, tiles in self._changes(states):
            self._paint(out, rows, x, y, tiles)
        return out

    def tile_ids(self, states: np.ndarray) -> np.ndarray:
        """(N, size, size) int64 ids into `tiles`: cell (y, x) of a state's frame is
        `tiles[ids[y, x]]`, exactly as `render` paints it."""
        states = np.atleast_2d(np.asarray(states, dtype=np.int64))
        if len(states) == 1:
            ids = self.base_ids.copy()
            for x, y, tile in self._state_changes(states[0]):
                ids[y, x] = tile
            return ids[None]
        ids = np.repeat(self.base_ids[None], len(states), axis=0)
        for rows, x, y, tiles in self._changes(states):
            ids[rows, y, x] = tiles
        return ids
