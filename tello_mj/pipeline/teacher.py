"""A trained pilot as DAgger's expert for rooms of other looks: the teacher.

A model trained in the grey room flies it well and other looks badly. As an expert it sees every
state of a flight as the grey room would show it (the room's grey twin, `Rig.render_grey`), keeps
its own memory along the flight (it sees each state, whoever acts), and labels the state with its
command. A learner that flies the room's own look then learns to act as the teacher acts in the
grey room: the same labels for the same state, whatever its surfaces, lights and camera effects.
Its labels are the teacher's, mistakes included; the optimal-path oracle is not asked.
"""

from tello_mj.pipeline import flight


class Teacher:
  """Labels a flight's states with `model`'s command for their grey twins, rendered by `rig`.

  `model`: a flight policy (e.g. train_jax.policy.ModelPolicy); `reset()` starts a flight.
  `frames`: the grey twins it saw this flight, in order.
  """

  def __init__(self, model, rig):
    self.model, self.rig = model, rig
    self.frames = []

  def reset(self) -> None:
    self.frames = []
    if hasattr(self.model, "reset"):
      self.model.reset()

  def label(self, obs: flight.Observation) -> tuple[int, int]:
    """(command, its one-command mask) for the state of `obs`, seen in the grey room."""
    self.frames.append(self.rig.render_grey())
    command = int(self.model(obs._replace(image=self.frames[-1])))
    return command, 1 << command
