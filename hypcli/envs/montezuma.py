"""Montezuma's Revenge (ALE) with DQN preprocessing, a direct ALE driver and a room loader.

Two ways to run the game, giving identical 4x84x84 uint8 states:

* `make_montezuma_env`: the gymnasium stack (AtariPreprocessing: frame skip 4, max-pool of
  the last two frames, 84x84 grayscale with area interpolation; FrameStackObservation(4)),
  for agents.
* `MontezumaSim`: the same preprocessing done directly on the ALE, for collectors that jump
  between saved states. The gymnasium frame stack keeps stale frames after `restoreState`;
  the sim instead counts the steps since the last jump and reports when its stack again
  holds only frames of the current trajectory (`stack_valid`).

RAM addresses are from ../shared/notes/montezuma.md (index = address - 0x80).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import ale_py
import cv2
import gymnasium as gym
import numpy as np
from gymnasium.wrappers import AtariPreprocessing, FrameStackObservation

from hypcli.errors import HypError

gym.register_envs(ale_py)
ale_py.ALEInterface.setLoggerMode(ale_py.LoggerMode.Error)  # no banner on every env

MONTEZUMA_ID = "ALE/MontezumaRevenge-v5"
FRAME_SKIP = 4
OBS_SIDE = 84
STACK = 4
NUM_ROOMS = 24  # level-1 rooms 0..23

# RAM indices
RAM_ROOM, RAM_X, RAM_Y, RAM_STATUS = 3, 42, 43, 30
RAM_RESPAWN, RAM_LIVES, RAM_INVENTORY, RAM_ROW = 55, 58, 65, 80
RAM_JUMP, RAM_FALL = 86, 88

STANDING_STATUS = (0x00, 0x2A)  # standing, running
LADDER_STATUS = (0x3E, 0x52)
ROPE_STATUS = (0x7B, 0x90)
START_LIVES = 5
TOP_FLOOR_Y = 235  # the top corridor every room shares (room loader walks along it)

NOOP, FIRE, UP, RIGHT, LEFT, DOWN = 0, 1, 2, 3, 4, 5
UPRIGHT, UPLEFT, DOWNRIGHT, DOWNLEFT, UPFIRE, RIGHTFIRE, LEFTFIRE = 6, 7, 8, 9, 10, 11, 12
NUM_ACTIONS = 18


def pyramid_row(room: int) -> int:
    """The pyramid row (RAM 80) of a level-1 room: 0 for rooms 0-2, 1: 3-7, 2: 8-14, 3: 15-23."""
    check_room(room)
    return 0 if room <= 2 else 1 if room <= 7 else 2 if room <= 14 else 3


def check_room(room: int) -> int:
    """The room, or a HypError naming it if it is not a level-1 room."""
    if not isinstance(room, (int, np.integer)) or not 0 <= room < NUM_ROOMS:
        raise HypError(f"unknown room {room!r}: level-1 rooms are 0-{NUM_ROOMS - 1}")
    return int(room)


def make_montezuma_env(*, sticky: float = 0.0, noop_max: int = 0,
                       max_episode_steps: int | None = None) -> gym.Env:
    """The DQN-preprocessed env: observations are (4, 84, 84) uint8, oldest frame first.

    `noop_max=0` keeps resets deterministic; the paper's agents use sticky actions 0 too.
    """
    kwargs: dict[str, object] = {"frameskip": 1, "repeat_action_probability": sticky}
    if max_episode_steps is not None:
        kwargs["max_episode_steps"] = max_episode_steps * FRAME_SKIP
    env = gym.make(MONTEZUMA_ID, **kwargs)
    env = AtariPreprocessing(env, noop_max=noop_max, frame_skip=FRAME_SKIP, screen_size=OBS_SIDE,
                             grayscale_obs=True)
    return FrameStackObservation(env, STACK)


@dataclass(frozen=True)
class PlayerState:
    """What the RAM says about the player."""

    room: int
    x: int
    y: int
    status: int
    lives: int
    respawn: int
    falling: int
    jumping: int

    @property
    def standing(self) -> bool:
        """On a floor and in control: standing or running, not falling, jumping or dying."""
        return (self.status in STANDING_STATUS and self.falling == 0 and self.jumping == 0xFF
                and self.respawn == 0)

    @property
    def on_ladder(self) -> bool:
        return self.status in LADDER_STATUS

    @property
    def dying(self) -> bool:
        return self.respawn != 0


def read_player(ram: np.ndarray) -> PlayerState:
    """The player's state from a RAM snapshot (128 bytes)."""
    return PlayerState(room=int(ram[RAM_ROOM]), x=int(ram[RAM_X]), y=int(ram[RAM_Y]),
                       status=int(ram[RAM_STATUS]), lives=int(ram[RAM_LIVES]),
                       respawn=int(ram[RAM_RESPAWN]), falling=int(ram[RAM_FALL]),
                       jumping=int(ram[RAM_JUMP]))


class MontezumaSim:
    """The ALE driven directly, with the wrappers' preprocessing and a rebuildable frame stack.

    The ALE is created through gymnasium so its settings match `make_montezuma_env` exactly;
    stepped the same way from a reset, the two give identical observations.
    """

    def __init__(self, seed: int = 0, sticky: float = 0.0) -> None:
        self._env = gym.make(MONTEZUMA_ID, frameskip=1, repeat_action_probability=sticky)
        self._env.reset(seed=seed)
        self.ale = self._env.unwrapped.ale
        self._screens = (np.empty((210, 160), np.uint8), np.empty((210, 160), np.uint8))
        self._stack = np.empty((STACK, OBS_SIDE, OBS_SIDE), np.uint8)
        self.steps_since_jump = 0
        self.agent_steps = 0  # all steps taken, for throughput figures
        self._anchors: dict[int, ale_py.ALEState] = {}
        self._fill_stack()
        self.start_state = self.ale.cloneState()

    def close(self) -> None:
        self._env.close()

    def reset(self) -> np.ndarray:
        """Back to the start of the game (room 1), as the wrappers' reset leaves it."""
        self.ale.reset_game()
        self._fill_stack()
        return self.observation()

    def _frame(self) -> np.ndarray:
        np.maximum(self._screens[0], self._screens[1], out=self._screens[0])
        return cv2.resize(self._screens[0], (OBS_SIDE, OBS_SIDE), interpolation=cv2.INTER_AREA)

    def _fill_stack(self) -> None:
        self.ale.getScreenGrayscale(self._screens[0])
        self._screens[1].fill(0)
        self._stack[:] = self._frame()[None]
        self.steps_since_jump = 0

    def step(self, action: int) -> float:
        """One agent step (4 frames) with the wrappers' max-pooling; returns the reward."""
        reward = 0.0
        ale = self.ale
        for t in range(FRAME_SKIP):
            reward += ale.act(action)
            if t == FRAME_SKIP - 2:
                ale.getScreenGrayscale(self._screens[1])
            elif t == FRAME_SKIP - 1:
                ale.getScreenGrayscale(self._screens[0])
        self._stack[:-1] = self._stack[1:]
        self._stack[-1] = self._frame()
        self.steps_since_jump += 1
        self.agent_steps += 1
        return reward

    def observation(self) -> np.ndarray:
        """The current (4, 84, 84) uint8 stack, oldest frame first (a copy)."""
        return self._stack.copy()

    def observation_into(self, out: np.ndarray) -> None:
        """Copy the stack into a preallocated (4, 84, 84) slot without an extra allocation."""
        out[...] = self._stack

    @property
    def stack_valid(self) -> bool:
        """Whether every frame in the stack was produced since the last restore or placement."""
        return self.steps_since_jump >= STACK

    def player(self) -> PlayerState:
        return read_player(self.ale.getRAM())

    def clone(self) -> ale_py.ALEState:
        return self.ale.cloneState()

    def restore(self, state: ale_py.ALEState) -> None:
        """Jump to a saved state. The ALE does not restore the screen, so the stack is zeroed
        and becomes valid again after STACK steps."""
        self.ale.restoreState(state)
        self._stack.fill(0)
        self.steps_since_jump = 0

    def place(self, x: int, y: int, settle: int = STACK) -> PlayerState:
        """Move the player inside the current room and let `settle` NOOP steps run.

        Only place at floor heights that are known to be solid: inside a floor the player
        also reads as standing, and UP there climbs an imaginary ladder.
        """
        self.ale.setRAM(RAM_X, int(x))
        self.ale.setRAM(RAM_Y, int(y))
        self.steps_since_jump = 0
        for _ in range(settle):
            self.step(NOOP)
        return self.player()

    def load_room(self, room: int) -> ale_py.ALEState:
        """Enter a level-1 room through the game's own room load; returns (and caches) its anchor.

        From the start state, the room byte is set to a horizontal neighbour, the pyramid row
        to the target's, and the player walks across the top corridor's screen edge into the
        target room (from the left neighbour, else from the right one). The anchor is the
        state a few steps after arrival, standing, with all 5 lives. The sim is left there.
        """
        room = check_room(room)
        if room in self._anchors:
            self.restore(self._anchors[room])
            return self._anchors[room]
        if room == 1:
            self.restore(self.start_state)
        elif not self._walk_in(room):
            raise RuntimeError(f"room {room} did not load through either neighbour")
        self._anchors[room] = self.clone()
        self.restore(self._anchors[room])
        return self._anchors[room]

    def _walk_in(self, room: int) -> bool:
        for neighbour, x, action in ((room - 1, 140, RIGHT), (room + 1, 12, LEFT)):
            if not 0 <= neighbour < NUM_ROOMS:
                continue
            self.restore(self.start_state)
            self.ale.setRAM(RAM_ROOM, neighbour)
            self.ale.setRAM(RAM_ROW, pyramid_row(room))
            self.place(x, TOP_FLOOR_Y, settle=2)
            for _ in range(40):
                self.step(action)
                if self.player().room != neighbour:
                    break
            for _ in range(3):
                self.step(NOOP)
            p = self.player()
            if p.room == room and p.lives == START_LIVES and p.standing:
                return True
        return False


def ladder_probe(sim: MontezumaSim) -> bool:
    """A table-free oracle for "at a ladder base": does pressing UP mount a ladder and rise?

    The state is cloned, UP is pressed for 8 frames and the state is restored, which leaves
    the stack invalid for STACK steps (probe between recordings). True when the player was
    standing, ended on a ladder (not a rope) and rose at least 3 px.
    """
    before = sim.player()
    state = sim.clone()
    for _ in range(2 * FRAME_SKIP):
        sim.ale.act(UP)
    after = sim.player()
    sim.restore(state)
    return before.standing and after.on_ladder and after.room == before.room and after.y - before.y >= 3


def ram_to_pixel(x: float, y: float) -> tuple[float, float]:
    """Screen (column, row) of the player's feet in a 210x160 frame, from RAM x and y.

    Measured on room 1: the sprite spans columns x-1..x+6 and its bottom row is 327 - y.
    """
    return x + 2.5, 327.0 - y


@dataclass
class Descent:
    """One climb down a ladder: the player after placement and after every DOWN step."""

    wait: int
    players: list[PlayerState] = field(default_factory=list)

    @property
    def end(self) -> PlayerState:
        return self.players[-1]

    @property
    def settled(self) -> bool:
        """Whether the climb ended standing still on a floor, alive."""
        return len(self.players) >= 2 and self.players[-1].standing and \
            self.players[-2].standing and self.players[-1].y == self.players[-2].y


CLIMB_MAX_STEPS = 80
CLIMB_WAITS = (0, 20, 40, 60)


def climb_down(sim: MontezumaSim, room: int, top: tuple[int, int], *,
               max_steps: int = CLIMB_MAX_STEPS, waits: tuple[int, ...] = CLIMB_WAITS,
               on_step: Callable[[MontezumaSim, PlayerState], object] | None = None) -> Descent:
    """Hold DOWN from a ladder top until the player stands still on a floor again.

    The player starts from `room`'s anchor, waits `wait` NOOP steps, is placed on the top and
    holds DOWN. Enemies patrol some ladders (the room-4 spider): when the player dies, the
    climb is retried with the next wait. `on_step(sim, player)` is called after every DOWN
    step (a collector records there). Returns the first settled climb, else the last one.
    """
    anchor = sim.load_room(room)
    descent = Descent(wait=-1)
    for wait in waits:
        sim.restore(anchor)
        for _ in range(wait):
            sim.step(NOOP)
        start = sim.place(top[0], top[1], settle=2)
        descent = Descent(wait=wait, players=[start])
        mounted = False
        for _ in range(max_steps):
            sim.step(DOWN)
            p = sim.player()
            descent.players.append(p)
            if on_step is not None:
                on_step(sim, p)
            mounted = mounted or p.on_ladder
            if p.dying or (mounted and descent.settled):
                break
        if descent.settled:
            return descent
    return descent


def room_background(room: int, sim: MontezumaSim | None = None) -> np.ndarray:
    """An RGB (210, 160, 3) frame of a room without the player, for figures.

    From the room's anchor, the player is put at three far-apart places on the top corridor
    and one frame is taken each time, at the same emulator time (so enemies stand alike);
    the pixel-wise median removes the player, who covers each pixel in at most one frame.
    """
    own = sim is None
    sim = sim or MontezumaSim()
    try:
        anchor = sim.load_room(room)
        frames = []
        for x in (20, 77, 134):
            sim.restore(anchor)
            sim.ale.setRAM(RAM_X, x)
            sim.ale.act(NOOP)
            frames.append(sim.ale.getScreenRGB().copy())
        return np.median(np.stack(frames), axis=0).astype(np.uint8)
    finally:
        if own:
            sim.close()
