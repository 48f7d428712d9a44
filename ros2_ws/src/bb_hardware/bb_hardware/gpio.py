"""gpiozero pin adapters of the motor and encoder drivers (no rclpy).

``make_factory('')`` is gpiozero's default pin factory (lgpio on a Raspberry Pi running a
current OS), ``'lgpio'`` asks for it by name, ``'mock'`` is gpiozero's ``MockFactory`` with PWM
pins: the emulated hardware, whose output pins are read back (:meth:`MotorPins.read`) and whose
input pins are driven (:meth:`EncoderPins.drive`). A pin that does not exist, is in use or
cannot be opened raises :class:`bb_hardware.mpu6050_driver.DeviceError` naming it.
"""

from __future__ import annotations

from bb_hardware.hbridge import OFF, ChannelOutput
from bb_hardware.mpu6050_driver import DeviceError

FACTORIES = ('', 'lgpio', 'mock')
PULLS = ('up', 'down', 'none')


def make_factory(name: str):
    """A gpiozero pin factory by name (see module docstring); None is gpiozero's default."""
    if name not in FACTORIES:
        raise ValueError(f'pin_factory must be one of {FACTORIES}, got {name!r}')
    if name == 'mock':
        from gpiozero.pins.mock import MockFactory, MockPWMPin
        return MockFactory(pin_class=MockPWMPin)
    if name == 'lgpio':
        try:
            from gpiozero.pins.lgpio import LGPIOFactory
            return LGPIOFactory()
        except Exception as exc:   # no /dev/gpiochip*, no lgpio: say so
            raise DeviceError(f'the lgpio pin factory cannot be used here: {exc}') from exc
    return None


def _device(what: str, pin: int, build):
    try:
        return build()
    except Exception as exc:   # gpiozero's PinInvalidPin, GPIOPinInUse, BadPinFactory, OSError
        raise DeviceError(f'GPIO {pin} ({what}) cannot be used: {type(exc).__name__}: '
                          f'{exc}') from exc


class MotorPins:
    """One H-bridge channel: direction pins A and B, PWM enable (BCM numbers)."""

    def __init__(self, name: str, pins, frequency: float, factory=None):
        from gpiozero import DigitalOutputDevice, PWMOutputDevice
        a, b, pwm = (int(p) for p in pins)
        self.name = name
        self.pins = (a, b, pwm)
        self._devices = []
        try:
            self.dir_a = _device(f'{name} motor direction A', a, lambda: DigitalOutputDevice(
                a, initial_value=False, pin_factory=factory))
            self._devices.append(self.dir_a)
            self.dir_b = _device(f'{name} motor direction B', b, lambda: DigitalOutputDevice(
                b, initial_value=False, pin_factory=factory))
            self._devices.append(self.dir_b)
            self.pwm = _device(f'{name} motor PWM enable', pwm, lambda: PWMOutputDevice(
                pwm, initial_value=0.0, frequency=float(frequency), pin_factory=factory))
            self._devices.append(self.pwm)
        except DeviceError:
            self.close()
            raise

    def set(self, out: ChannelOutput) -> None:
        """Enable off first, then the direction, then the duty."""
        self.pwm.value = 0.0
        self.dir_a.value = bool(out.dir_a)
        self.dir_b.value = bool(out.dir_b)
        self.pwm.value = float(out.pwm)

    def read(self) -> ChannelOutput:
        """What the three pins are at (the pin states themselves, not what was asked)."""
        return ChannelOutput(int(bool(self.dir_a.pin.state)), int(bool(self.dir_b.pin.state)),
                             float(self.pwm.pin.state))

    def forget_history(self) -> None:
        """Mock pins record every state change (two per command on the PWM pin: 800 a second
        at 200 Hz, 230 MB an hour); drop the record (emulation)."""
        for d in self._devices:
            if hasattr(d.pin, 'clear_states'):
                d.pin.clear_states()

    def close(self) -> None:
        if len(self._devices) == 3:
            try:
                self.set(OFF)
            except Exception:   # noqa: BLE001 - closing anyway
                pass
        for d in self._devices:
            d.close()
        self._devices = []


class _Channel:
    """A strong reference for gpiozero's weakly held pin callback."""

    def __init__(self, channel: str, on_edge):
        self.channel = channel
        self.on_edge = on_edge

    def changed(self, ticks, state) -> None:
        self.on_edge(self.channel, int(bool(state)))


class EncoderPins:
    """One encoder's A and B inputs; ``on_edge(channel, level)`` at every edge of either."""

    def __init__(self, name: str, pins, on_edge, pull: str = 'up', factory=None):
        from gpiozero import DigitalInputDevice
        if pull not in PULLS:
            raise ValueError(f'encoder_pull must be one of {PULLS}, got {pull!r}')
        pull_up = {'up': True, 'down': False, 'none': None}[pull]
        self.name = name
        self.pins = tuple(int(p) for p in pins)
        self._devices = {}
        self._handlers = []
        try:
            for channel, pin in zip('ab', self.pins):
                dev = _device(f'{name} encoder {channel.upper()}', pin, lambda: DigitalInputDevice(
                    pin, pull_up=pull_up, active_state=None if pull_up is not None else True,
                    bounce_time=None, pin_factory=factory))
                self._devices[channel] = dev
        except DeviceError:
            self.close()
            raise
        for channel, dev in self._devices.items():
            handler = _Channel(channel, on_edge)
            self._handlers.append(handler)
            dev.pin.edges = 'both'
            dev.pin.when_changed = handler.changed

    def state(self) -> tuple[int, int]:
        """(A, B) levels now."""
        return (int(bool(self._devices['a'].pin.state)), int(bool(self._devices['b'].pin.state)))

    def drive(self, channel: str, level: int) -> None:
        """Emulation only (mock pins): put ``level`` on an input, as the encoder would."""
        pin = self._devices[channel].pin
        pin.drive_high() if level else pin.drive_low()

    def forget_history(self) -> None:
        """Mock pins record every state change; drop the record (long emulated runs)."""
        for d in self._devices.values():
            if hasattr(d.pin, 'clear_states'):
                d.pin.clear_states()

    def close(self) -> None:
        for d in self._devices.values():
            d.pin.when_changed = None
            d.close()
        self._devices = {}
