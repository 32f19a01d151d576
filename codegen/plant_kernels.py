"""The simulation plant of any PlantModel (derive/plant_model.py) as C: x' = [q', M(q)^-1 rhs].

codegen/plant.py prints the IWP's accelerations in coefficient form, which holds only while they
are affine in fixed factors (the IWP's M is constant); a Furuta pendulum's M depends on q1, so here
the kernel solves M(q) q'' = rhs(q, q', u; theta) itself, for any number of coordinates, with an
unrolled LDL^T factorisation (M is symmetric positive definite for a mechanical plant: no pivoting,
no square root) whose divisions are by the pivots d_i > 0. The expressions are left unsimplified:
CasADi's common-subexpression elimination shares the factor's entries, and the closed-form inverse
of a 3 x 3 M would be far longer than the factorisation.

Friction: the PlantModel's terms (viscous, Coulomb as tanh(q'/eps) of derive/friction.py) and,
beyond the model, the run's Coulomb levels c_i tanh(q_i'/eps) per coordinate (V, the input's units),
as the IWP's simulator takes them (sim option `coulomb`; 0 is the model as declared).

Beside the dynamics: M(q) itself (the binding refuses a theta whose M is not positive definite),
the regressor Y of M q'' - rhs(q, q', 0) = Y theta when the dynamics are linear in theta (the
identification's), and the encoder per channel kind.

    plant_files_for(plant, config_ref) -> [(path, text)] of plant/<prefix>plant_f64.h and .c
    simulator_files(plant, config_ref, specs) -> the kit's sim/: the ABI header (sim_files), the
        controller list (controllers_header) and c_runtime's plant_sim.hpp, plant_runner.cpp
"""
import dataclasses
import json

import sympy as sp

from derive import friction as friction_model
from derive import measurement

from . import backend as backends, emit, render
from .controllers import Kernel


def prefix(plant):
    return f"{plant.c_prefix}plant_f64"


def constant_argument(constant):
    """The C name of a plant constant: its config key's last part (plant.gravity -> gravity)."""
    return constant.config_key.rsplit(".", 1)[-1]


def coulomb_symbols(plant):
    return tuple(sp.Symbol(f"c_coulomb{i + 1}", nonnegative=True) for i in range(len(plant.coordinates)))


def ldl_solve(mass, rhs):
    """x with M x = rhs for a symmetric positive definite M, by M = L D L^T unrolled (no pivoting)."""
    n = mass.rows
    L = [[sp.Integer(0)] * n for _ in range(n)]
    d = [sp.Integer(0)] * n
    for j in range(n):
        d[j] = mass[j, j] - sum((L[j][k] ** 2 * d[k] for k in range(j)), sp.Integer(0))
        for i in range(j + 1, n):
            L[i][j] = (mass[i, j] - sum((L[i][k] * L[j][k] * d[k] for k in range(j)), sp.Integer(0))) / d[j]
    z = [sp.Integer(0)] * n
    for i in range(n):
        z[i] = rhs[i] - sum((L[i][k] * z[k] for k in range(i)), sp.Integer(0))
    x = [sp.Integer(0)] * n
    for i in reversed(range(n)):
        x[i] = z[i] / d[i] - sum((L[k][i] * x[k] for k in range(i + 1, n)), sp.Integer(0))
    return sp.Matrix(x)


def accelerations(plant):
    """q'' of M(q) q'' = rhs - the run's Coulomb terms, in q, q', u, theta, constants, c."""
    extra = sp.Matrix([c * friction_model.smooth_sign(coordinate.dq)
                       for c, coordinate in zip(coulomb_symbols(plant), plant.coordinates)])
    rhs = plant.rhs().applyfunc(lambda e: e.replace(sp.sign, friction_model.smooth_sign)) - extra
    return ldl_solve(sp.Matrix(plant.mass_matrix), rhs)


def regressor_of(plant):
    """(Y entries row-major, B) with M(q) q'' - rhs(q, q', 0) = Y theta and B = d rhs/du, when the
    dynamics are linear in theta (the Furuta's grouping); None otherwise (the IWP's M has
    theta1^2/(theta1 - theta5): it identifies in phi, simulation/identify.py)."""
    theta = [p.symbol for p in plant.theta]
    mass, rhs = sp.Matrix(plant.mass_matrix), plant.rhs()
    u = plant.input.symbol
    lhs = (mass * sp.Matrix([c.ddq for c in plant.coordinates]) - rhs.subs(u, 0)).applyfunc(sp.expand)
    Y = lhs.jacobian(theta)
    if any(e.free_symbols & set(theta) for e in Y) or (lhs - Y * sp.Matrix(theta)).applyfunc(sp.expand) != sp.zeros(*lhs.shape):
        return None
    B = rhs.diff(u)
    if any(e.free_symbols for e in B):
        return None
    return [Y[i, j] for i in range(Y.rows) for j in range(Y.cols)], list(B)


def dimensions(plant):
    upper = prefix(plant).upper()
    return {"x": f"{upper}_NUM_STATE", "xdot": f"{upper}_NUM_STATE", "theta": f"{upper}_NUM_THETA",
            "coulomb": f"{upper}_NUM_Q", "angles": f"{upper}_NUM_Q", "mass": f"{upper}_NUM_MASS",
            "ddq": f"{upper}_NUM_Q", "regressor": f"{upper}_NUM_REGRESSOR", "input_column": f"{upper}_NUM_Q"}


def kernels(plant):
    """The dynamics and the encoder models of the plant's channels, as Kernel rows."""
    q, dq = list(plant.q), list(plant.dq)
    constants = tuple((constant_argument(k), (k.symbol,)) for k in plant.constants)
    ddq = accelerations(plant)
    names = ", ".join(str(s) for s in q + dq)
    out = [Kernel("dynamics", "M(q) q'' = rhs(q, q', u; theta) of plant.spec.json",
                  f"x' = [q', q''] for x = [{names}]: q'' by M = L D L^T unrolled (M symmetric positive "
                  f"definite), rhs with the declared friction and the run's Coulomb levels "
                  f"c_i tanh(q_i'/{float(friction_model.COULOMB_WIDTH):g})",
                  (("theta", tuple(p.symbol for p in plant.theta)), *constants, ("coulomb", coulomb_symbols(plant)),
                   ("x", tuple(q + dq)), (str(plant.input.symbol), (plant.input.symbol,))),
                  (("xdot", tuple(dq) + tuple(ddq)),))]
    mass = sp.Matrix(plant.mass_matrix)
    out.append(Kernel("mass_matrix_kernel", "M(q) of plant.spec.json",
                      "M(q) row-major, for the options' check that M is positive definite (simulation/plant_sim.py)",
                      (("theta", tuple(p.symbol for p in plant.theta)), ("angles", tuple(q))),
                      (("mass", tuple(mass[i, j] for i in range(mass.rows) for j in range(mass.cols))),)))
    regressor = regressor_of(plant)
    if regressor is not None:
        ddq_symbols = tuple(c.ddq for c in plant.coordinates)
        out.append(Kernel("regressor_kernel", "M(q) q'' - rhs(q, q', 0) = Y(q, q', q'') theta",
                          "Y row-major (NQ x NTHETA) and the input's column B = d rhs/du: Y theta = B u "
                          "(identification, simulation/plant_identify.py)",
                          (*constants, ("x", tuple(q + dq)), ("ddq", ddq_symbols)),
                          (("regressor", tuple(regressor[0])), ("input_column", tuple(regressor[1])))))
    kinds = sorted({c.kind for c in plant.channels})
    if "rotary" in kinds:
        out.append(Kernel("quantise_rotary", "NOTES.md measurement chain",
                          "whole counts per revolution, floor-truncated, edges at phase (in counts)",
                          (("angle", (measurement.angle,)), ("counts", (measurement.counts,)),
                           ("phase", (measurement.phase,))),
                          (("q", (measurement.encoder_quantisation(),)),)))
    if "linear" in kinds:
        out.append(Kernel("quantise_linear", "NOTES.md measurement chain (a linear scale)",
                          "whole counts per metre, floor-truncated, edges at phase (in counts)",
                          (("angle", (measurement.angle,)), ("counts", (measurement.counts,)),
                           ("phase", (measurement.phase,))),
                          (("q", (sp.floor(measurement.angle * measurement.counts + measurement.phase)
                                  / measurement.counts,)),)))
    return tuple(out)


def context(plant):
    """What the plant templates render from: the prefix, the dimensions, the signature's pieces."""
    p = prefix(plant)
    return dict(prefix=p, upper=p.upper(), plant=plant, dims=plant.dims,
                constants=[constant_argument(k) for k in plant.constants],
                state_names=", ".join(str(s) for s in list(plant.q) + list(plant.dq)),
                theta_names=", ".join(str(t.symbol) for t in plant.theta),
                channels=plant.channels, input_name=str(plant.input.symbol),
                coordinate_names=", ".join(str(c.q) for c in plant.coordinates))


def plant_files_for(plant, config_ref):
    """[(path, text)] of plant/<prefix>plant_f64.h and .c for the PlantModel plant; config_ref: the
    spec_schema.ConfigRef the banners name."""
    backend = backends.DOUBLE
    p = prefix(plant)
    dims = dimensions(plant)
    built = kernels(plant)
    ctx = context(plant)
    ctx.update(header_kernels=[backend.kernel_source(dataclasses.replace(k, inline=True), (), p, "", dims)
                               for k in built if k.name == "dynamics"],
               kernels=[backend.kernel_source(k, (), p, "", dims) for k in built if k.name != "dynamics"],
               encoder_kinds=sorted({c.kind for c in plant.channels}),
               has_regressor=any(k.name == "regressor_kernel" for k in built))
    common = render.banner_context(f"{plant.name}: plant and encoder model for simulation", "double", config_ref)
    return [(f"plant/{p}.h", emit.with_banner(backend.render("plant_model.h.j2", **ctx), **common)),
            (f"plant/{p}.c", emit.with_banner(backend.render("plant_model.c.j2", **ctx), **common))]


def shape(plant):
    """The sim_abi.PlantShape of plant (its ABI's sizes and names)."""
    from . import sim_abi
    return sim_abi.PlantShape.of_spec(json.loads(plant.to_json()))


SIM_HEADER = "sim/plant_sim_abi.h"


def sim_files(plant, config_ref):
    """[(sim/plant_sim_abi.h, text)]: the simulator's structs, rules and plant calls for plant."""
    from . import sim_abi
    s = shape(plant)
    index = {str(c.q): i for i, c in enumerate(plant.coordinates)}
    actuated = [i for i, c in enumerate(plant.coordinates) if c.role == "actuated"]
    if len(actuated) != 1:
        raise ValueError(f"{plant.name}: the simulator takes one actuated coordinate, the plant has {len(actuated)}")
    ctx = context(plant)
    ctx.update(structs=sim_abi.sim_structs(s), conditions=sim_abi.options_conditions("finite", "(o)", s, disturbances=False),
               channel_index={c.name: index[c.coordinate] for c in plant.channels},
               actuated_speed_index=len(plant.coordinates) + actuated[0],
               peak_field=f"{s.actuated_channel}_speed_peak")
    common = render.banner_context(f"{plant.name}: the simulator's ABI", "double", config_ref)
    return [(SIM_HEADER, emit.with_banner(backends.DOUBLE.render("plant_sim.h.j2", **ctx), **common))]


# c_runtime's plant-generic simulator sources a model plant's kit carries in sim/ (byte for byte)
PLANT_RUNTIME_FILES = ("plant_sim.hpp", "plant_runner.cpp")
CONTROLLERS_HEADER = "sim/plant_sim_controllers.h"


def controllers_header(plant, specs, config_ref):
    """(sim/plant_sim_controllers.h, text): PLANT_SIM_CONTROLLERS(X), one X(PREFIX, UPPER,
    HAS_ADAPTIVE, precision, controller) per generated controller spec, for plant_runner.cpp."""
    includes, rows = [], []
    for spec in specs:
        adaptive = next(d.value for d in spec.dimensions if d.name == "NUM_ADAPTIVE")
        includes.append(f'#include "{spec.prefix}.h"')
        rows.append(f"  X({spec.prefix}, {spec.macro_prefix}, {1 if adaptive else 0}, {spec.precision}, "
                    f"{spec.controller})")
    body = ("#ifndef PLANT_SIM_CONTROLLERS_H\n#define PLANT_SIM_CONTROLLERS_H\n\n"
            f"/* The {plant.name}'s generated controllers whose closed loops plant_runner.cpp exports. */\n\n"
            + "\n".join(includes) + "\n\n#define PLANT_SIM_CONTROLLERS(X) \\\n" + " \\\n".join(rows)
            + "\n\n#endif /* PLANT_SIM_CONTROLLERS_H */\n")
    common = render.banner_context(f"{plant.name}: the simulator's controller list", "both", config_ref)
    return CONTROLLERS_HEADER, emit.with_banner(body, **common)


def simulator_files(plant, config_ref, specs):
    """Every sim/ file a model plant's kit needs for its simulator library: the ABI header, the
    controller list and c_runtime's plant-generic sources."""
    from . import resources
    return [*sim_files(plant, config_ref), controllers_header(plant, specs, config_ref),
            *((f"sim/{name}", (resources.C_RUNTIME_DIR / name).read_text()) for name in PLANT_RUNTIME_FILES)]
