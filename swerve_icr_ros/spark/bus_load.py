"""
How much of the CAN bus the drive uses: an estimate from the configured rates.

Frame length is the worst case of a CAN 2.0B extended data frame with ``n`` data bytes:
67 fixed bits (SOF, 29-bit id with SRR/IDE/RTR, control, CRC, ACK, EOF, 3-bit interframe
space) plus ``8 n`` data bits, plus one stuff bit per 4 bits of the stuffable part (SOF to
CRC, ``54 + 8 n`` bits). Eight data bytes give 160 bits.
"""

from dataclasses import dataclass


@dataclass(frozen=True)
class BusLoad:
    """Frames per second and bit-rate share, in total and per direction."""

    frames_per_second: float
    transmitted_per_second: float
    received_per_second: float
    bits_per_second: float
    bitrate: float

    @property
    def percent(self) -> float:
        """Share of the bitrate, in %."""
        return 100.0 * self.bits_per_second / self.bitrate

    def __str__(self) -> str:
        """One line for logs and diagnostics."""
        return (f'{self.frames_per_second:.0f} frames/s ({self.transmitted_per_second:.0f} '
                f'sent, {self.received_per_second:.0f} received), {self.percent:.1f} % of '
                f'{self.bitrate / 1e6:g} Mbit/s (worst-case bit stuffing)')


def frame_bits(data_bytes: int) -> int:
    """Worst-case length in bits of an extended data frame, interframe space included."""
    stuffable = 54 + 8 * data_bytes
    return 67 + 8 * data_bytes + (stuffable - 1) // 4


# Broadcasts every SPARK sends whatever we configure: legacy status 0 (1 s) and the
# unique-id broadcast (4 bytes; a SPARK MAX every 1 s, a Flex every 1 to 2 s).
BACKGROUND = ((1.0, 8), (1.0, 4))


def estimate_bus_load(config, module_count: int, write_rate: float,
                      bitrate: float) -> BusLoad:
    """
    Estimate the load of ``module_count`` modules under ``config`` (a SparkDriveConfig).

    Sent: one heartbeat per period and, at ``write_rate`` Hz, a velocity and a position
    setpoint per module. Received, per device: STATUS_0, 1 and 2, STATUS_3 on steer devices,
    and the :data:`BACKGROUND` broadcasts.
    """
    periods = config.status_periods
    sent = [(1.0 / config.heartbeat_period, 8), (2 * module_count * write_rate, 8)]
    per_drive = [(1000.0 / periods[0], 8), (1000.0 / periods[1], 8),
                 (1000.0 / periods[2], 8), *BACKGROUND]
    per_steer = per_drive + [(1000.0 / periods[3], 8)]
    received = [(rate * module_count, size) for rate, size in per_drive + per_steer]
    tx = sum(rate for rate, _ in sent)
    rx = sum(rate for rate, _ in received)
    bits = sum(rate * frame_bits(size) for rate, size in sent + received)
    return BusLoad(frames_per_second=tx + rx, transmitted_per_second=tx,
                   received_per_second=rx, bits_per_second=bits, bitrate=bitrate)
