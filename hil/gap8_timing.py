"""The GAP8 compute-time model (``--timing gap8``), calibrated from RV32 instruction counts.

bench/firmware.py runs the firmware core's kernel on QEMU's RV32IMC (-icount shift=0,
where minstret counts instructions exactly) and writes the counts below
(``python bench/firmware.py --update``).  The model turns them into GAP8 cluster cycles
with these assumptions:

* **The passes run.**  Refinement stops once a pass moves no pixel by more than 1e-3 px
  (hil.kernel), so a frame is charged the passes it ran (``passes``: KernelResult.passes,
  which hil.firmware passes in), not the most its configuration allows.
* **The kernel runs on the cluster** (firmware/gap8/): its integer passes split by row
  bands over the 8 cluster cores, and so do a refine pass's warp taps (about 600
  soft-float instructions per row or column); the solve and the other serial work run on
  core 0; all at the cluster's 175 MHz.  The split loses 10 % to fork and join, unequal bands and
  L1 bank conflicts (``parallel_efficiency``: an assumption, not a measurement).
* **IPC.**  The cluster cores execute one instruction per cycle, except that ``mulh``
  takes 5 cycles (OpenHW Group, CV32E40P user manual, "Pipeline Details": the RI5CY core's
  successor, with the same multiplier) and a taken branch 3.  Each sample of a pass forms
  four int64 products (Σgx·G2, Σgy·G2, ΣG2², ΣG2·dI), each a ``mul`` and a ``mulh``: 16
  cycles more per sample than its instruction count.  Load-use stalls are taken as
  scheduled away.  A refine pass's warp (36 taps) and smoothing (25) use 32-bit ``mul``s.
* **Xpulp.**  GAP8's cores have hardware loops, post-increment loads and ``p.mac``, which
  plain RV32IMC lacks.  Per sample, the two inner loops (Sobel, sums) close 2 loops,
  advance 5 pointers and do 5 int32 multiply-adds: hardware loops remove the 2 loop
  branches, post-increment loads the 5 pointer updates, ``p.mac`` the 5 adds, so 12
  instructions fewer per sample (``xpulp_saved_per_sample``), and no taken-branch penalty.
  The same 12 come off a refine pass's samples, whose warp loops gain more: there the
  model errs on the slow side.
* **Soft float.**  The serial work is mostly libgcc's float32 routines, which branch and
  use ``mulhu``: 1.5 cycles per instruction (``serial_cpi``, an assumption).
* **The IMU path** (CONFIG flags 2 and 3 with FRAME's fields): the plain first pass (for
  SUMS), then the de-rotated single pass, an integer pass charged as the others; or
  ``passes`` + 1 homography passes, integer passes too (each pixel's source from the
  pass's fixed-point homography: a reciprocal by one ``divu`` and a Newton step, then the
  36-tap warp and the int64 sums of the weighted features), charged at ``imu_cpi`` over
  the cores, without the Xpulp saving: their per-pixel code at stride 1 holds 27
  ``mulh``/``mulhu`` (16 for the source, 9 for the sums, 2 for the weight) and one
  ``divu``, which takes up to 35 cycles on the CV32E40P ("Pipeline Details"), per about
  950 instructions: (27 · 4 + 34) / 950 = 0.15 cycles more per instruction.  A
  homography pass reads prev from L2 wherever its rows go (firmware/gap8/cluster.c
  cannot band them); the model charges it the DMA of a refine pass, which errs on the
  fast side.
* **DMA.**  Each pass brings its rows into L1 in bands: both frames and two halo rows per
  band of 8 rows, 2.25 frame sizes per pass, at 1 byte per cycle, not overlapped with the
  compute (``dma_cycles_per_byte``: an assumption; the cluster code waits for each band).
* Not modelled: the frame's transfer over WiFi or UART (see bench/link.py), the FC's
  protocol work, and the camera.
"""

from __future__ import annotations

from dataclasses import dataclass

# -- measured on RV32 by bench/firmware.py (regenerate: python bench/firmware.py --update) --
RV32_COUNTS = {
    "frame_px": (160, 160),
    "per_sample": {  # instructions per sample, by scheme, stride and pass
        ("centered", 1): {"first": 94.27, "refine": 473.739},
        ("centered", 2): {"first": 113.256, "refine": 1179.116},
        ("centered", 4): {"first": 117.531, "refine": 2347.06},
        ("centered", 8): {"first": 126.575, "refine": 2466.325},
        ("centered", 16): {"first": 146.2, "refine": 2583.02},
        ("centered", 32): {"first": 191.6, "refine": 2832.68},
        ("thesis", 1): {"first": 84.137, "refine": 448.093},
        ("thesis", 2): {"first": 97.167, "refine": 463.277},
        ("thesis", 4): {"first": 101.356, "refine": 464.789},
        ("thesis", 8): {"first": 110.222, "refine": 499.238},
        ("thesis", 16): {"first": 129.49, "refine": 542.77},
        ("thesis", 32): {"first": 174.16, "refine": 645.92},
    },
    "serial": {  # per frame outside the passes (solves, set-up), each pass run, taps/index
        "thesis": {"base": 10503.5, "per_refine": 10649.2, "taps_per_index": 718.4},
        "centered": {"base": 10531.0, "per_refine": 11819.0, "taps_per_index": 718.1},
    },
    "imu_per_sample": {  # the IMU path: its single pass (stride 1), a homography pass
        ("centered", 1): {"single": 345.339, "homography": 957.582},
        ("centered", 4): {"homography": 5083.192},
        ("thesis", 1): {"single": 335.111, "homography": 951.549},
        ("thesis", 4): {"homography": 3008.452},
    },
    "imu_serial": {  # per frame outside its passes, and each homography pass beyond one
        "thesis": {"base": 47691.5, "per_pass": 25990.4},
        "centered": {"base": 73649.0, "per_pass": 27674.4},
    },
    "solve": 7839,
}
# -- end of measured counts --

MEASURED_STRIDES = (1, 2, 4, 8, 16, 32)
IMU_STRIDES = (1, 4)  # the IMU path's homography passes, measured at these strides


@dataclass(frozen=True)
class Gap8Model:
    """Compute time of one frame on the AI-deck's GAP8 cluster (see the module docstring)."""

    clock_hz: float = 175e6
    cores: int = 8
    parallel_efficiency: float = 0.9
    mulh_per_sample: int = 4
    mulh_extra_cycles: int = 4
    xpulp_saved_per_sample: float = 12.0
    serial_cpi: float = 1.5
    imu_cpi: float = 1.15
    dma_frames_per_pass: float = 2.25
    dma_cycles_per_byte: float = 1.0
    counts: dict | None = None

    def per_sample(self, scheme: str, stride: int, table: str = "per_sample", strides=MEASURED_STRIDES) -> dict:
        """Measured instructions per sample of the nearest measured stride at or below."""
        entries = (self.counts or RV32_COUNTS)[table]
        for candidate in sorted((s for s in strides if s <= stride), reverse=True):
            if (scheme, candidate) in entries:
                return entries[(scheme, candidate)]
        return entries[("thesis", 1)]

    def integer_pass(self, instructions_per_sample: float, n_samples: int) -> float:
        """Cluster cycles of one integer pass split over the cores (IPC, Xpulp, mulh)."""
        per = instructions_per_sample - self.xpulp_saved_per_sample + self.mulh_per_sample * self.mulh_extra_cycles
        return per * n_samples / (self.cores * self.parallel_efficiency)

    def cycles(self, width: int, height: int, stride: int, scheme: str, refine: int, n_samples: int,
               passes: int | None = None, imu: bool = False) -> dict:
        """Cluster cycles of one frame, by part: passes, serial, dma, and total.

        passes: the refinement passes run (KernelResult.passes; None: ``refine``, the most
        the configuration allows); imu: whether the IMU path ran (CONFIG flags 2, 3 and
        FRAME's fields), whose homography passes run at ``imu_cpi`` on every core."""
        counts = self.counts or RV32_COUNTS
        run = refine if passes is None else passes
        first = self.integer_pass(self.per_sample(scheme, stride)["first"], n_samples)
        if imu:
            imu_table = self.per_sample(scheme, stride, "imu_per_sample", IMU_STRIDES)
            imu_serial = counts["imu_serial"].get(scheme, counts["imu_serial"]["thesis"])
            if refine:
                homography = (imu_table["homography"] * n_samples * self.imu_cpi
                              / (self.cores * self.parallel_efficiency))
                work = first + (run + 1) * homography
                serial_instructions = imu_serial["base"] + imu_serial["per_pass"] * run
            else:
                single = self.per_sample(scheme, 1, "imu_per_sample", IMU_STRIDES)["single"]
                work, serial_instructions = first + self.integer_pass(single, n_samples), imu_serial["base"]
            frames_moved = 2 + run if refine else 2  # the plain pass and each IMU pass
        else:
            serial_counts = counts["serial"].get(scheme, counts["serial"]["thesis"])
            taps = (run * serial_counts["taps_per_index"] * (width + height) * self.serial_cpi
                    / (self.cores * self.parallel_efficiency))
            work = first + run * self.integer_pass(self.per_sample(scheme, stride)["refine"], n_samples) + taps
            serial_instructions = serial_counts["base"] + serial_counts["per_refine"] * run
            frames_moved = 1 + run
        serial = serial_instructions * self.serial_cpi
        dma = frames_moved * self.dma_frames_per_pass * width * height * self.dma_cycles_per_byte
        return {"passes": work, "serial": serial, "dma": dma, "total": work + serial + dma}

    def seconds(self, config, n_samples: int, passes: int | None = None, imu: bool = False) -> float:
        """The modelled compute time [s] of one frame for a hil.kernel.KernelConfig, with the
        refinement passes run and whether the IMU path ran (``cycles``)."""
        cycles = self.cycles(config.width, config.height, config.stride, config.scheme, config.refine, n_samples,
                             passes, imu)
        return cycles["total"] / self.clock_hz
