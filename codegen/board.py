"""The kit's board example (board/): an STM32F4-shaped application of one f32 controller, the
whole of a firmware around it (two 16-bit timers in encoder mode, a timer interrupt at T, a DAC,
the reset and vector table, a linker script) against a register header written from the
reference manual, built for the M4 by the kit's CMake with its Cortex-M4F toolchain file.
"""
import math

from . import backend as backends, examples, resources

BOARD_DIR = "board"
TIMER_CLOCK_HZ = 16_000_000  # the STM32F4's APB1 timer clock after reset (HSI 16 MHz, no PLL)
FILES = ("stm32f4_regs.h", "iwp_board_stm32f4.c", "startup_stm32f4.c", "stm32f4.ld")


def board_spec(specs):
    """The controller the board runs: the READMEs' example (rac, f32) when generated, else the
    first f32 controller; None without one."""
    f32 = [s for s in specs if s["precision"] == "f32"]
    chosen = [s for s in f32 if (s["controller"], s["precision"]) == examples.README_EXAMPLE]
    return (chosen or f32 or [None])[0]


def timer_setting(period, clock=TIMER_CLOCK_HZ):
    """(PSC, ARR) of a 16-bit timer whose update period (PSC + 1)(ARR + 1)/clock is nearest T."""
    ticks = clock * period
    psc = max(0, math.ceil(ticks / 65536.0) - 1)
    arr = max(1, round(ticks / (psc + 1))) - 1
    return psc, arr


def files(cfg, specs):
    """(path, text) of board/, or nothing when no f32 controller was generated."""
    spec = board_spec(specs)
    if spec is None or cfg.plant.model != "iwp":  # its zero count and encoder wiring are the IWP rig's
        return []
    backend = backends.FLOAT
    lit = backend.literal
    psc, arr = timer_setting(cfg.timing.period)
    context = dict(c=examples.controller_context(spec), regenerate=resources.regenerate_command(cfg.source),
                   period_text=f"{cfg.timing.period * 1e3:g} ms", timer_clock=TIMER_CLOCK_HZ, psc=psc, arr=arr,
                   saturation=f"{cfg.actuator.saturation:g}", zero=lit(0.0), one=lit(1.0), half=lit(0.5),
                   half_scale=lit(4095 / 2), config_sha256=cfg.content_hash)
    return [(f"{BOARD_DIR}/{name}", backend.render(f"kit/board/{name}.j2", **context)) for name in FILES]
