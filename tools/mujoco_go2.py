"""Loads gait's Go2 URDF (or another URDF) into MuJoCo with gait's simulator
settings: imported by tools/gen_mujoco_traces.py and tools/bench_mujoco.py."""
import mujoco

COMPILER = ('<mujoco><compiler inertiafromgeom="false" discardvisual="true" '
            'fusestatic="true" balanceinertia="false"/></mujoco>')


def load_urdf_text(urdf, actuated, timestep=0.005, armature=0.1, kp=20.0, kv=0.5,
                   cone=mujoco.mjtCone.mjCONE_PYRAMIDAL, iterations=200, tolerance=1e-12):
    """A floating robot on a floor plane; robot-robot contacts off; PD as position
    actuators with the URDF efforts as force limits; implicitfast."""
    return urdf_spec(urdf, actuated, timestep, armature, kp, kv, cone, iterations,
                     tolerance).compile()


def urdf_spec(urdf, actuated, timestep=0.005, armature=0.1, kp=20.0, kv=0.5,
              cone=mujoco.mjtCone.mjCONE_PYRAMIDAL, iterations=200, tolerance=1e-12,
              floor=True, friction=1.0, floating=True):
    """load_urdf_text's model before compiling (an mjSpec), optionally without
    the floor, with another friction coefficient, or with the base welded to
    the world (floating=False)."""
    head = urdf.index(">", urdf.index("<robot")) + 1
    spec = mujoco.MjSpec.from_string(urdf[:head] + COMPILER + urdf[head:])
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = cone
    spec.option.iterations = iterations
    spec.option.tolerance = tolerance
    if floating:
        spec.worldbody.first_body().add_freejoint()
    for g in spec.geoms:
        g.contype, g.conaffinity = 1, 0  # no self-collision
        g.friction = [friction, 0.005, 0.0001]
    if floor:
        plane = spec.worldbody.add_geom()
        plane.type = mujoco.mjtGeom.mjGEOM_PLANE
        plane.size = [0, 0, 1]
        plane.contype, plane.conaffinity = 1, 1
        plane.friction = [friction, 0.005, 0.0001]
    for j in spec.joints:
        if j.type != mujoco.mjtJoint.mjJNT_FREE:
            j.armature = armature
    if actuated:
        for j in spec.joints:
            if j.type == mujoco.mjtJoint.mjJNT_FREE:
                continue
            a = spec.add_actuator()
            a.target = j.name
            a.trntype = mujoco.mjtTrn.mjTRN_JOINT
            a.set_to_position(kp=kp, kv=kv)
            effort = j.actfrcrange[1] if j.actfrcrange[1] > 0 else 1e9
            a.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            a.forcerange = [-effort, effort]
    return spec


def default_pose(model, first=1):
    """The Go2's default joint angles, from joint `first` on (1: after the
    free joint; 0 for a model with its base welded)."""
    pose = []
    for j in range(first, model.njnt):
        name = model.joint(j).name
        if "hip" in name:
            pose.append(0.0)
        elif "thigh" in name:
            pose.append(0.8 if name.startswith("F") else 1.0)
        else:
            pose.append(-1.5)
    return pose
