"""Object shift: a training-time augmentation that moves the things an arm acts on, not the robot or the fixtures.

A task declares only which world axes its objects and zones may be translated along (`Task.shift_axes`): nothing
fixed in its scene depends on where they lie (a table, not a wall between them). Everything else is read from the
recorded episodes:

- **when an object rests** (before it first moves `MOVED` from where it started: picked up, pushed) — only then may
  a training item show it elsewhere; a zone (a target on the table, never moved) until an object has been let go on
  it, plus one action chunk;
- **what each arm acts on**, from its gripper channel: a close (action < `CLOSED`) grasps the object nearest to the
  gripper site; from the arm's previous release until it lets go, the arm is after that object, and while it
  carries one, after the zone it lets go on (if any lies within `FAR` of that point: the rack of tube_sorting or
  the handover point are no zones, so what goes there never moves);
- **how much an action follows**: an arm's target within `NEAR` (xy) of the entity it is after moves with it fully,
  beyond `FAR` not at all, linearly in between, so a reach bends from where it started (a fixed slot, home) onto the
  shifted object, a carry from a shifted object onto a fixed slot.

Per training item each entity draws an offset uniformly in ±shift per axis; objects a task declares one piece at
rest (`Task.shift_together`: a pen's barrel and its cap) share their first one's. The item's environment state moves
those entities (their poses and their positions seen from each gripper); each arm's action chunk moves by
weight × the offset of the entity it is after (x, y and the rail carriage along y). The robot's own state is never
moved, so an item is a counterfactual the expert would have produced: the same arm reaching for an object that lies
elsewhere. With 50 demonstrations a state policy otherwise keys its reach on an episode's layout (tube_sorting:
16/20 on training seeds, 0/20 on unseen ones, the grasps 1-6 cm off the tube).
"""

from __future__ import annotations

import numpy as np

MOVED = 0.005  # m: an object has moved once this far from where it rested at the episode start
CLOSED = 0.5  # gripper action below this: closed
NEAR = 0.06  # m (xy): an arm target this close to what the arm is after follows its shift fully
FAR = 0.12  # m (xy): beyond this, not at all
RAIL_AXIS = "y"  # the arms' rail carriages travel along world y: a `<side>_rail` is a y coordinate (m)


def _prox(d):
    """Attachment weight in [0, 1] of a target at xy distance d (m) from an entity."""
    return np.clip((FAR - d) / (FAR - NEAR), 0.0, 1.0)


class ObjectShift:
    """The object shift of one dataset (see the module doc): built once from its columns (numpy, one row per
    frame), applied per training item with `apply`."""

    def __init__(self, names: dict[str, list[str]], columns: dict[str, np.ndarray], objects, zones, sides,
                 axes, shift: float, chunk: int, together=()):
        from recorder.dataset import ACTION, ENV_STATE, STATE

        self.shift, self.axes = float(shift), tuple(axes)
        self.entities = [*objects, *zones]
        self.n_obj = len(objects)
        # the entity whose offset each entity takes: its own, or its group's first object's
        self.source = np.arange(len(self.entities))
        for group in together:
            for o in group[1:]:
                self.source[self.entities.index(o)] = self.entities.index(group[0])
        env_names, act_names, st_names = names[ENV_STATE], names[ACTION], names[STATE]
        ecol = {n: i for i, n in enumerate(env_names)}
        acol = {n: i for i, n in enumerate(act_names)}
        scol = {n: i for i, n in enumerate(st_names)}
        n_ax = len(self.axes)
        # environment state: an entity's own coordinate and its position seen from each gripper move with it
        m = np.zeros((len(env_names), len(self.entities) * n_ax), dtype=np.float32)
        for e, ent in enumerate(self.entities):
            for a, ax in enumerate(self.axes):
                for name in [f"{ent}_{ax}", *(f"{ent}_rel_{s}_{ax}" for s in sides)]:
                    if name in ecol:
                        m[ecol[name], e * n_ax + a] = 1.0
        self.env_matrix = m
        # action columns each arm's offset goes to: per axis its coordinate, and the rail for y
        self.act_cols = [[([acol[f"{s}_{ax}"]] + ([acol[f"{s}_rail"]] if ax == RAIL_AXIS and f"{s}_rail" in acol
                                                   else [])) for ax in self.axes] for s in sides]
        ep = columns["episode_index"]
        env, act, st = columns[ENV_STATE], columns[ACTION], columns[STATE]
        n = len(ep)
        pos = {o: env[:, [ecol[f"{o}_{c}"] for c in ("x", "y", "z")]] for o in objects}
        zxy = {z: env[:, [ecol[f"{z}_x"], ecol[f"{z}_y"]]] for z in zones}
        self.valid = np.ones((n, len(self.entities)), dtype=bool)  # entity may be shown moved in frame f
        self.target = np.full((n, len(sides)), -1, dtype=np.int64)  # entity each arm is after in frame f
        self.weight = np.zeros((n, len(sides)), dtype=np.float32)  # how much its target there follows it
        starts = np.flatnonzero(np.r_[True, ep[1:] != ep[:-1]])
        for lo, hi in zip(starts, [*starts[1:], n], strict=True):
            for e, o in enumerate(objects):
                moved = np.linalg.norm(pos[o][lo:hi] - pos[o][lo], axis=1) > MOVED
                self.valid[lo:hi, e] = np.arange(hi - lo) < (np.argmax(moved) if moved.any() else hi - lo)
            for k, s in enumerate(sides):
                grip = st[lo:hi, [scol[f"{s}_x"], scol[f"{s}_y"]]]
                target = act[lo:hi, [acol[f"{s}_x"], acol[f"{s}_y"]]]
                closed = act[lo:hi, acol[f"{s}_gripper"]] < CLOSED
                edges = np.flatnonzero(np.diff(closed.astype(np.int8)))
                closes = [t + 1 for t in edges if closed[t + 1]]
                opens = [t + 1 for t in edges if not closed[t + 1]]
                grasps = []  # (close, open, object index or -1, zone index or -1), frames within the episode
                for c in closes:
                    o_end = next((t for t in opens if t > c), hi - lo)
                    near = [np.linalg.norm(pos[o][lo + c, :2] - grip[c]) for o in objects]
                    obj = int(np.argmin(near)) if near and min(near) < FAR else -1
                    at = grip[min(o_end, hi - lo - 1)]
                    zd = [np.linalg.norm(zxy[z][lo] - at) for z in zones]
                    zone = int(np.argmin(zd)) if zd and min(zd) < FAR and o_end < hi - lo else -1
                    grasps.append((c, o_end, obj, zone))
                    if zone >= 0:  # a zone stays put in an item until one chunk after something is let go on it
                        e = self.n_obj + zone
                        self.valid[lo + o_end + chunk : hi, e] = False
                for f in range(hi - lo):
                    cands = []
                    nxt = next((g for g in grasps if g[1] > f), None)  # the object being reached or carried
                    if nxt is not None and nxt[2] >= 0:
                        o = nxt[2]
                        rest = pos[objects[o]][lo + nxt[0], :2]
                        cands.append((float(_prox(np.linalg.norm(target[f] - rest))), o))
                    cur = next((g for g in reversed(grasps) if g[0] <= f < g[1] + chunk), None)  # carried to a zone
                    if cur is not None and cur[3] >= 0:
                        z = cur[3]
                        cands.append((float(_prox(np.linalg.norm(target[f] - zxy[zones[z]][lo]))), self.n_obj + z))
                    if cands:
                        w, e = max(cands, key=lambda c: c[0])
                        if w > 0:
                            self.target[lo + f, k], self.weight[lo + f, k] = e, w

    def apply(self, frames, chunk_rows, env_state, action, offsets) -> None:
        """Shift a batch in place: rows `frames` (B,), their action chunks' rows (B, C), environment states
        (B, n_env), or (B, T, n_env) with an observation history (diffusion: each step of it alike), and action
        chunks (B, C, n_action) by offsets (B, entities, axes; m)."""
        offsets = offsets[:, self.source] * self.valid[frames][:, :, None]  # a moved entity stays where it is
        move = offsets.reshape(len(frames), -1) @ self.env_matrix.T
        env_state += move[:, None, :] if env_state.ndim == 3 else move
        tgt, w = self.target[chunk_rows], self.weight[chunk_rows]  # (B, C, arms)
        b = np.arange(len(frames))[:, None]
        for k, cols in enumerate(self.act_cols):
            d = offsets[b, np.maximum(tgt[:, :, k], 0)] * w[:, :, k, None]  # (B, C, axes); w = 0 where none
            for a, cs in enumerate(cols):
                for c in cs:
                    action[:, :, c] += d[:, :, a]
