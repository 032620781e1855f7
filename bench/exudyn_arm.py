"""The planar SRMS in Exudyn (bench-only: ``pip install exudyn==1.13.6``, setup.py's ``bench`` extra).

The same arm as test/multibody_reference.py, built from Exudyn's own items, so that
bench/bench_exudyn.py can time the flexible-multibody code a user would pick instead of srms:

* each link (L, m per length, EI) is cut into ``n`` primary segments of l = L / n; rigid
  bodies (``ObjectRigidBody2D``) of length l / 2, l, ..., l, l / 2 (mass m l_k, inertia
  m l_k^3 / 12 about the centre) are joined by revolute joints (``ObjectJointRevolute2D``)
  at the middle of each primary segment, each with a rotational spring EI / l
  (``ObjectConnectorCoordinateSpringDamper`` on the two bodies' angles);
* shoulder: a revolute joint to the ground at O1 with the joint spring; released, its
  back-driven gear train adds the output-side gear inertia Ig1 on the relative rotation,
  which for the fixed base is the root body's absolute angle (the reference's
  G^T diag(Ig) G term): Ig1 is added to the root body's rotary inertia;
* elbow and wrist: revolute joints with the locked joint springs (a released elbow or
  wrist couples two bodies' rates through its gear inertia: not built, ValueError);
* end effector (rigid, massless, L3) and payload: one rigid body (Mp, Ip about G) with its
  centre G at L3 + a from O3;
* fixed base; the shoulder torque tau(t) is a ``LoadCoordinate`` on the root body's angle.

Integration: Exudyn's generalised-alpha solver (index 3, fixed step ``h``, spectral radius
``rho``), Newton tolerances ``newton_rtol``.  The output is the reference's: the payload
centre's deflection relative to the rigid arm at the same joint angles (Shuttle frame), on
the sample times.  Coordinates of the bodies are Exudyn's displacements from the straight
reference configuration (every body at the angle pi/2 of theta = (90, 0, 0) deg).

:class:`ExudynTreeArm` is the same chain in minimal coordinates (``ObjectKinematicTree``): a
cross-check of the formulation (bench/bench_exudyn.py ``--tree`` times it).
"""
from __future__ import annotations

import math

import numpy as np

import exudyn as exu
import exudyn.itemInterface as ei

__all__ = ["ExudynArm", "ExudynTreeArm"]


def _E(a):
    return np.stack([np.cos(a), np.sin(a)], axis=-1)


class ExudynArm:
    """The Exudyn model of ``arm`` (fixed base) with ``n`` primary segments per link, the
    shoulder driven by ``torque(t)`` [N m]."""

    def __init__(self, arm, n, torque):
        if arm.base != "fixed":
            raise ValueError("the Exudyn model is built for the fixed base")
        if any(not lk for lk in arm.locked[1:]):
            raise ValueError("a released elbow or wrist is not built (gear inertia on two bodies)")
        self.arm, self.n = arm, int(n)
        th = arm.theta
        phi0 = np.cumsum(th)                              # link 1, link 2, payload absolute angles
        lam = np.asarray(arm.joint_stiffness, float)
        ig = np.asarray(arm.joint_inertia, float)
        self.container = exu.SystemContainer()           # kept: it owns the system
        self.mbs = mbs = self.container.AddSystem()
        ground = mbs.AddObject(ei.ObjectGround())
        gnode = mbs.AddNode(ei.NodePointGround())
        g_coord = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=gnode, coordinate=0))
        start = np.zeros(2)
        prev = None                                       # (body, node, marker at its far end, angle marker)
        joint_spring, joint_pos = lam[0], (ground, start)
        self.nodes = []                                   # root1, tip1, root2, tip2, payload
        for (L, m, EI), phi in zip(((arm.L1, arm.m1, arm.EI1), (arm.L2, arm.m2, arm.EI2)), phi0[:2]):
            seg = L / self.n
            lk = np.full(self.n + 1, seg)
            lk[0] = lk[-1] = 0.5 * seg
            e = _E(phi)
            s = 0.0
            for k, l in enumerate(lk):
                c = start + (s + 0.5 * l) * e
                node = mbs.AddNode(ei.NodeRigidBody2D(referenceCoordinates=[c[0], c[1], phi]))
                inertia = m * l**3 / 12.0
                if prev is None:                           # the shoulder's back-driven gear train
                    inertia += ig[0]
                body = mbs.AddObject(ei.ObjectRigidBody2D(physicsMass=m * l, physicsInertia=inertia,
                                                          nodeNumber=node))
                near = mbs.AddMarker(ei.MarkerBodyPosition(bodyNumber=body, localPosition=[-0.5 * l, 0.0, 0.0]))
                ang = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=node, coordinate=2))
                if k == 0:
                    self.nodes.append(node)
                    if prev is None:                       # shoulder: to the ground at O1
                        gm = mbs.AddMarker(ei.MarkerBodyPosition(bodyNumber=ground, localPosition=[0.0, 0.0, 0.0]))
                        mbs.AddObject(ei.ObjectJointRevolute2D(markerNumbers=[gm, near]))
                        spring_markers = [g_coord, ang]
                    else:                                  # elbow
                        mbs.AddObject(ei.ObjectJointRevolute2D(markerNumbers=[prev[2], near]))
                        spring_markers = [prev[3], ang]
                    stiff = joint_spring
                else:                                      # a bending spring inside the link
                    mbs.AddObject(ei.ObjectJointRevolute2D(markerNumbers=[prev[2], near]))
                    spring_markers, stiff = [prev[3], ang], EI / seg
                mbs.AddObject(ei.ObjectConnectorCoordinateSpringDamper(markerNumbers=spring_markers,
                                                                       stiffness=float(stiff)))
                far = mbs.AddMarker(ei.MarkerBodyPosition(bodyNumber=body, localPosition=[0.5 * l, 0.0, 0.0]))
                prev = (body, node, far, ang)
                s += l
            self.nodes.append(prev[1])
            start = start + L * e
            joint_spring = lam[1]
        # wrist, end effector and payload
        c = arm.L3 + arm.a
        e = _E(phi0[2])
        g = start + c * e
        self.g0 = g
        node = mbs.AddNode(ei.NodeRigidBody2D(referenceCoordinates=[g[0], g[1], phi0[2]]))
        body = mbs.AddObject(ei.ObjectRigidBody2D(physicsMass=arm.Mp, physicsInertia=arm.Ip, nodeNumber=node))
        near = mbs.AddMarker(ei.MarkerBodyPosition(bodyNumber=body, localPosition=[-c, 0.0, 0.0]))
        ang = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=node, coordinate=2))
        mbs.AddObject(ei.ObjectJointRevolute2D(markerNumbers=[prev[2], near]))
        mbs.AddObject(ei.ObjectConnectorCoordinateSpringDamper(markerNumbers=[prev[3], ang], stiffness=float(lam[2])))
        self.nodes.append(node)
        self.phi0 = np.array([phi0[0], phi0[0], phi0[1], phi0[1], phi0[2]])
        root_angle = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=self.nodes[0], coordinate=2))
        mbs.AddLoad(ei.LoadCoordinate(markerNumber=root_angle, load=0.0,
                                      loadUserFunction=lambda mbs_, t, load: torque(t)))
        self.sensors = [mbs.AddSensor(ei.SensorNode(nodeNumber=nd, storeInternal=True, writeToFile=False,
                                                    outputVariableType=exu.OutputVariableType.Coordinates))
                        for nd in self.nodes]
        mbs.Assemble()
        self.n_coordinates = mbs.systemData.ODE2Size()
        self.n_constraints = mbs.systemData.AEsize()

    def settings(self, duration, h, sample_dt, rho=0.7, newton_rtol=1e-10, newton_atol=1e-6, sparse=True):
        sc = exu.SimulationSettings()
        ti = sc.timeIntegration
        ti.endTime = float(duration)
        ti.numberOfSteps = int(round(duration / h))
        ti.verboseMode = 0
        ti.generalizedAlpha.spectralRadius = rho
        ti.generalizedAlpha.computeInitialAccelerations = True
        ti.newton.relativeTolerance = newton_rtol
        ti.newton.absoluteTolerance = newton_atol
        ti.adaptiveStep = False
        sc.solutionSettings.writeSolutionToFile = False
        sc.solutionSettings.sensorsWritePeriod = sample_dt
        sc.displayStatistics = False
        sc.displayComputationTime = False
        sc.linearSolverType = exu.LinearSolverType.EigenSparse if sparse else exu.LinearSolverType.EXUdense
        return sc

    def simulate(self, duration, h, sample_dt, **kw):
        """Integrate from rest; returns (t (k,), deflection (k, 2)) at the sample times."""
        sc = self.settings(duration, h, sample_dt, **kw)
        if not exu.SolveDynamic(self.mbs, sc, solverType=exu.DynamicSolverType.GeneralizedAlpha):
            raise RuntimeError("Exudyn's solver failed")
        return self.deflection()

    def deflection(self):
        data = [np.asarray(self.mbs.GetSensorStoredData(s)) for s in self.sensors]
        t = data[0][:, 0]
        ang = np.stack([d[:, 3] for d in data], axis=1) + self.phi0   # absolute angles
        r1 = ang[:, 0]
        r2 = ang[:, 2] - ang[:, 1]
        r3 = ang[:, 4] - ang[:, 3]
        a = np.cumsum(np.stack([r1, r2, r3], axis=1), axis=1)
        arm = self.arm
        g_rigid = arm.L1 * _E(a[:, 0]) + arm.L2 * _E(a[:, 1]) + (arm.L3 + arm.a) * _E(a[:, 2])
        g = self.g0 + data[4][:, 1:3]
        return t, g - g_rigid


class ExudynTreeArm:
    """The same chain in minimal coordinates: Exudyn's ``ObjectKinematicTree`` (one revolute-z
    joint per body, its relative angle a coordinate; no constraints), the bending, joint and
    wrist springs as the tree's joint P control about the held angles, the shoulder torque
    through its ``forceUserFunction``; the shoulder gear inertia on the root body as above."""

    def __init__(self, arm, n, torque):
        if arm.base != "fixed" or any(not lk for lk in arm.locked[1:]):
            raise ValueError("built for the fixed base with the elbow and wrist locked")
        self.arm, self.n = arm, int(n)
        lam = np.asarray(arm.joint_stiffness, float)
        ig = np.asarray(arm.joint_inertia, float)
        lengths, masses, inert, stiff = [], [], [], []
        for j, (L, m, EI) in enumerate(((arm.L1, arm.m1, arm.EI1), (arm.L2, arm.m2, arm.EI2))):
            seg = L / self.n
            lk = np.full(self.n + 1, seg)
            lk[0] = lk[-1] = 0.5 * seg
            lengths += list(lk)
            masses += list(m * lk)
            inert += list(m * lk**3 / 12.0)
            stiff += [lam[j]] + [EI / seg] * self.n
        inert[0] += ig[0]
        c = arm.L3 + arm.a
        self.lengths = np.array(lengths)
        nb = len(lengths) + 1
        coms = [[0.5 * l, 0.0, 0.0] for l in lengths] + [[c, 0.0, 0.0]]
        masses.append(arm.Mp)
        inert.append(arm.Ip)
        stiff.append(lam[2])
        offsets = [[0.0, 0.0, 0.0]] + [[l, 0.0, 0.0] for l in lengths]
        q0 = np.zeros(nb)
        q0[0] = arm.theta[0]                               # straight arm at theta = (90, 0, 0) deg
        q0[len(lengths) // 2] = arm.theta[1]
        q0[-1] = arm.theta[2]
        self.q0 = q0
        self.container = exu.SystemContainer()
        self.mbs = mbs = self.container.AddSystem()
        node = mbs.AddNode(ei.NodeGenericODE2(referenceCoordinates=[0.0] * nb, initialCoordinates=list(q0),
                                              initialCoordinates_t=[0.0] * nb, numberOfODE2Coordinates=nb))
        fvec = np.zeros(nb)

        def force(mbs_, t, item, q, q_t):
            fvec[0] = torque(t)
            return fvec

        mbs.AddObject(ei.ObjectKinematicTree(
            nodeNumber=node, jointTypes=[exu.JointType.RevoluteZ] * nb, linkParents=list(range(-1, nb - 1)),
            jointTransformations=exu.Matrix3DList([np.eye(3)] * nb),
            jointOffsets=exu.Vector3DList(offsets),
            linkInertiasCOM=exu.Matrix3DList([np.diag([0.0, 0.0, J]) for J in inert]),
            linkCOMs=exu.Vector3DList(coms), linkMasses=masses,
            jointPositionOffsetVector=list(q0), jointPControlVector=stiff, jointDControlVector=[0.0] * nb,
            jointVelocityOffsetVector=[0.0] * nb, jointForceVector=[0.0] * nb,
            forceUserFunction=force))
        self.sensor = mbs.AddSensor(ei.SensorNode(nodeNumber=node, storeInternal=True, writeToFile=False,
                                                  outputVariableType=exu.OutputVariableType.Coordinates))
        mbs.Assemble()
        self.n_coordinates = nb
        self.n_constraints = 0

    settings = ExudynArm.settings
    simulate = ExudynArm.simulate

    def deflection(self):
        data = np.asarray(self.mbs.GetSensorStoredData(self.sensor))
        t, q = data[:, 0], data[:, 1:]
        absang = np.cumsum(q, axis=1)
        arm = self.arm
        g = _E(absang[:, :-1]).transpose(0, 2, 1) @ self.lengths + (arm.L3 + arm.a) * _E(absang[:, -1])
        k2 = len(self.lengths) // 2                        # link 2's root body
        a = np.cumsum(np.stack([q[:, 0], q[:, k2], q[:, -1]], axis=1), axis=1)
        g_rigid = arm.L1 * _E(a[:, 0]) + arm.L2 * _E(a[:, 1]) + (arm.L3 + arm.a) * _E(a[:, 2])
        return t, g - g_rigid
