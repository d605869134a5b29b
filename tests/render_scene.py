"""A small PyBullet scene for the render tests and benchmark: the point-agent world whose
agents are shown as cylinders in a PyBullet client (no physics), so rendering can be tested
without the robot world."""

from __future__ import annotations

import numpy as np

from pssim.kinematic import KinematicWorld


class CylinderPuppetWorld(KinematicWorld):
    """KinematicWorld + a DIRECT PyBullet client with a plane and one cylinder per agent."""

    def __init__(self, scenario, radius: float = 0.035, height: float = 0.05):
        super().__init__(scenario)
        import pybullet as p
        import pybullet_data
        self.p = p
        self.client = p.connect(p.DIRECT)
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=self.client)
        p.loadURDF("plane.urdf", physicsClientId=self.client)
        vis = p.createVisualShape(p.GEOM_CYLINDER, radius=radius, length=height, rgbaColor=[0.2, 0.6, 0.25, 1],
                                  physicsClientId=self.client)
        nose = p.createVisualShape(p.GEOM_BOX, halfExtents=[radius * 0.5, radius * 0.15, height * 0.52],
                                   rgbaColor=[0.9, 0.9, 0.9, 1], visualFramePosition=[radius * 0.5, 0, 0],
                                   physicsClientId=self.client)
        self.height = height
        self.body_ids = []
        for _ in range(scenario.N):
            b = p.createMultiBody(0, -1, vis, [0, 0, height / 2], physicsClientId=self.client)
            p.createMultiBody(0, -1, nose, [0, 0, height / 2], physicsClientId=self.client)
            self.body_ids.append(b)
        self._noses = [b + 1 for b in self.body_ids]

    def _sync(self, obs):
        p = self.p
        for b, nb, pos, h in zip(self.body_ids, self._noses, obs.positions, obs.headings):
            q = p.getQuaternionFromEuler([0, 0, float(np.arctan2(h[1], h[0]))])
            p.resetBasePositionAndOrientation(b, [pos[0], pos[1], self.height / 2], q, physicsClientId=self.client)
            p.resetBasePositionAndOrientation(nb, [pos[0], pos[1], self.height / 2], q, physicsClientId=self.client)
        return obs

    def reset(self, seed):
        return self._sync(super().reset(seed))

    def step(self):
        return self._sync(super().step())

    def close(self):
        if self.p.isConnected(self.client):
            self.p.disconnect(self.client)
