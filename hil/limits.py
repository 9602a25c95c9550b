"""The device's limits and the protocol's numbers, defined once.

The Python device kernel (hil.kernel), the emulated application (hil.firmware), the
protocol codec (hil.protocol) and the C firmware all take their constants from here:
the C header ``firmware/core/tauhil_constants.h`` is generated from this module
(``python -m hil.limits > firmware/core/tauhil_constants.h``), and a test checks that
the committed header equals the generated one.

Every value is a plain ``int`` or ``float`` so that it has one spelling in C.  Units
are in the names.  docs/PROTOCOL.md explains the protocol's numbers; docs/MODEL.md
(section "Device kernel") explains the fixed-point formats.
"""

from __future__ import annotations

import sys

from reference import estimator as _estimator, refine as _refine

# -- frames and estimator settings the device accepts ------------------------------
MIN_SIDE_PX = 3  # the 3x3 Sobel needs one interior pixel
MAX_SIDE_PX = 324  # the HM01B0's native 324x324; every bound in hil.kernel holds up to it
MAX_STRIDE = 64
MAX_REFINE = _estimator.REFINE_MAX_PASSES  # refinement passes, as the reference allows
SCALE_MIN, SCALE_MAX = _refine.SCALE_LIMITS  # a frame-to-frame image scale outside is implausible
STOP_SHIFT_PX = _refine.STOP_SHIFT_PX  # refinement stops once a pass moves no pixel further than this
PIVOT_MIN = 1e-6  # float32 elimination: a pivot below this fraction of the largest diagonal is singular

# -- fixed-point formats of the refinement warp (docs/MODEL.md, "Device kernel") ----
COORD_FRACTION_BITS = 16  # source coordinates are Q16.16
WEIGHT_BITS = 12  # quintic B-spline weights are Q0.12, summing to 4,096
WARP_TAP_REACH = _refine.TAP_REACH  # the warp reads taps floor - 2 .. floor + 3 (six per axis)
WARP_FRACTION_BITS = 8  # the warped frame is Q8.8 grey levels

# -- the IMU path (docs/MODEL.md, "A camera that rotates"; hil.kernel_imu) ---------
MAX_TURN_RAD = 0.5  # a rotation between frames beyond this is implausible: the estimate is invalid
MAX_ROTATION_SHIFT_PX = 64  # nor a rotational shift of more than this anywhere in the frame
HOMOGRAPHY_LINEAR_BITS = 50  # a homography pass's X2 and Y2 coefficients stay below 2^50 (int64 sums)
HOMOGRAPHY_CONSTANT_BITS = 52  # and its constant terms below 2^52, or the pass is invalid
DEN_MIN_Q40_BITS = 32  # a source whose P0z (Q40) is below 2^32 (2^-8) counts as outside

# -- the application protocol (docs/PROTOCOL.md) -----------------------------------
PROTOCOL_VERSION = 2
MESSAGE_CRC_BYTES = 2  # CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) ends every message
MAX_RANGES = 8  # byte ranges one MISSING reports
MAX_ERROR_TEXT_BYTES = 80
DEVICE_NAME_BYTES = 16

MSG_HELLO = 0x01
MSG_INFO = 0x02
MSG_CONFIG = 0x03
MSG_CONFIGURED = 0x04
MSG_FRAME = 0x10
MSG_CHUNK = 0x11
MSG_QUERY = 0x12
MSG_MISSING = 0x13
MSG_RESULT = 0x20
MSG_SUMS = 0x21
MSG_ERROR = 0x7F

# A prefix names the field its constants are values of (ERR_: ERROR's code; CAP_: INFO's
# capabilities; CONFIG_, FRAME_HAS_, RESULT_: CONFIG's, FRAME's imu_flags and RESULT's
# flags): hil.protocol gathers each prefix into a class, so no other constant may start so.
ERR_MALFORMED = 1
ERR_VERSION = 2
ERR_BAD_CONFIG = 3
ERR_TOO_LARGE = 4
ERR_CRC = 5  # the frame's CRC-32 does not match its bytes
ERR_NOT_CONFIGURED = 6
ERR_BUSY = 7
ERR_UNKNOWN_TYPE = 8
ERR_SHAPE = 9
ERR_CORRUPT = 10  # a message's own CRC-16 does not match
ERR_NO_FRAME = 11  # QUERY for a frame the device neither holds nor answered

CAP_THESIS = 1 << 0
CAP_CENTERED = 1 << 1
CAP_REFINE = 1 << 2
CAP_SUMS = 1 << 3
CAP_CRTP_RESULTS = 1 << 4
CAP_TIMING_MODEL = 1 << 5
CAP_COUNTS_INSTRUCTIONS = 1 << 6  # RESULT's compute field counts instructions
CAP_DEROTATE = 1 << 7  # removes the gyro's rotational flow (FRAME's IMU fields)
CAP_TILTED_PLANE = 1 << 8  # solves with the ceiling normal FRAME carries

CONFIG_REPORT_SUMS = 1 << 0
CONFIG_RESULTS_OVER_CRTP = 1 << 1
CONFIG_DEROTATE = 1 << 2
CONFIG_TILTED_PLANE = 1 << 3

FRAME_HAS_GYRO = 1 << 0
FRAME_HAS_NORMAL = 1 << 1

RESULT_VALID = 1 << 0
RESULT_NO_PREVIOUS = 1 << 1  # the first frame, or frame seq - 1 was never computed
RESULT_FILTERED_VALID = 1 << 2
RESULT_FRESH = 1 << 3  # the first result since the estimator state was reset (new session or CONFIG)
RESULT_COMPUTE_INSTRUCTIONS = 1 << 4  # compute holds instructions retired, not microseconds

SCHEME_THESIS = 0
SCHEME_CENTERED = 1

# -- CPX (Bitcraze's framing) ------------------------------------------------------
CPX_TCP_MTU = 1022  # header + data
CPX_UART_MTU = 100  # header + data
CPX_HEADER_BYTES = 2
CPX_TARGET_STM32 = 1
CPX_TARGET_ESP32 = 2
CPX_TARGET_HOST = 3
CPX_TARGET_GAP8 = 4
CPX_FUNCTION_SYSTEM = 1
CPX_FUNCTION_CONSOLE = 2
CPX_FUNCTION_CRTP = 3
CPX_FUNCTION_WIFI_CTRL = 4
CPX_FUNCTION_APP = 5
CPX_FUNCTION_TEST = 14
CPX_FUNCTION_BOOTLOADER = 15
CRTP_APP_PORT = 13
CRTP_APP_CHANNEL = 2
CRTP_MAX_PAYLOAD_BYTES = 30


def constants() -> dict[str, int | float]:
    """Every constant of this module, by name, in definition order."""
    return {name: value for name, value in globals().items()
            if name.isupper() and isinstance(value, (int, float)) and not isinstance(value, bool)}


def c_header() -> str:
    """The C header with every constant as ``#define TAUHIL_<NAME>``."""
    lines = ["/* Generated by `python -m hil.limits` from hil/limits.py: do not edit. */",
             "#ifndef TAUHIL_CONSTANTS_H", "#define TAUHIL_CONSTANTS_H", ""]
    for name, value in constants().items():
        text = f"{value!r}f" if isinstance(value, float) else (f"0x{value:02X}" if name.startswith("MSG_") else str(value))
        lines.append(f"#define TAUHIL_{name} {text}")
    lines += ["", "#endif /* TAUHIL_CONSTANTS_H */", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.stdout.write(c_header())
