"""A PD position loop over a PD attitude loop: a controller of my own for quad_smc_nn."""

from dataclasses import dataclass

from quad_smc_nn.core.cascade import CascadedController, Registered
from quad_smc_nn.core.params import ParamGroup, spec


@dataclass(frozen=True)
class MyPdParams(ParamGroup):
    """My controller's group: ROS parameters my_pd.*, scenario section my_pd."""

    GROUP = 'my_pd'
    kp: float = spec(6.0, '1/s^2', 'position gain', 0.0, 100.0)
    kd: float = spec(4.0, '1/s', 'velocity gain', 0.0, 100.0)
    ka: float = spec(400.0, '1/s^2', 'attitude gain', 0.0, 1e4)
    kw: float = spec(40.0, '1/s', 'attitude rate gain', 0.0, 1e3)


class MyPd(CascadedController):
    """PD on position to desired angles (the base's), PD on the angles to torques."""

    Params = MyPdParams

    def reset(self):
        super().reset()
        for name in ('kp', 'kd', 'ka', 'kw'):  # one column of gains: one world or many
            setattr(self, name, self.column([getattr(t, name) for t in self.tuning]))

    def compute(self, x, ref):
        """Return the four rotor speeds (rad/s) for state x and reference ref."""
        ops, m, c = self.ops, self.mass, self.model
        phi, p, theta, q, psi, r, px, vx, py, vy, pz, vz = x
        acc = [a + self.kp * (d - s) + self.kd * (dv - v) for a, d, s, dv, v in zip(
            ref.acceleration, ref.position, (px, py, pz), ref.velocity, (vx, vy, vz))]
        u1 = ops.clip(m * (acc[2] + c.gravity) / (ops.cos(phi) * ops.cos(theta)),
                      self.thrust_min, self.thrust_max)
        roll, pitch = self.filtered_angles(*self.desired_angles(
            m * acc[0] / u1, m * acc[1] / u1, psi))
        u2 = (roll[2] + self.ka * (roll[0] - phi) + self.kw * (roll[1] - p)) / c.b1
        u3 = (pitch[2] + self.ka * (pitch[0] - theta) + self.kw * (pitch[1] - q)) / c.b2
        u4 = (ref.yaw_acceleration + self.ka * (ref.yaw - psi)
              + self.kw * (ref.yaw_rate - r)) / c.b3
        return self.rotor_command(u1, u2, u3, u4)


ENTRY = Registered(MyPd, 'my PD', 'PD position over PD attitude')
