"""The physics core: numpy and scipy only, never rclpy.

- :mod:`.earth`: the spherical, rotating Earth (R, g, U, nu).
- :mod:`.motion`: the ship's route as segments, and the kinematic quantities of
  Koshlyakov (1962) eqs. (1.5) and (4.1).
- :mod:`.koshlyakov`: the gyrohorizon-compass, Koshlyakov (1962) eqs. (1.4), (1.7).
- :mod:`.stability`: (2.2), Hurwitz, Floquet, averaging, estimates from the signal.
- :mod:`.bashirov`: the gimbaled gyrocompass of Bashirov (1983).
"""
