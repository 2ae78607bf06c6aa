"""Sensor models of the simulator: each a frozen dataclass of parameters (presets cite their
datasheet or seed) and a pure render function of the ray caster, the scene, the pose(s) and a
``np.random.Generator``. The same inputs and generator state give bit-identical outputs.

=============  ==========================================  ============================
module         models (presets)                            render
=============  ==========================================  ============================
lidar          LidarModel (VLP16, OS1_32)                  render_sweep -> LidarSweep
depth          DepthModel (L515)                           render_depth -> DepthImage
thermal        ThermalModel (LEPTON_35, A70, XT2_640)      render_thermal -> ThermalImage
rgb            RgbModel (L515_RGB, BLACKFLY_INSPECTION)    render_rgb -> RgbImage
acoustic       AcousticModel (SORAMA_L642)                 render_acoustic -> AcousticImage
imu            ImuModel (BMI085, OS1_IMU)                  imu_samples -> ImuSamples
ambient        AmbientModel (DHT11_*, SHT31_*)             ambient_samples -> AmbientSamples
=============  ==========================================  ============================
"""

from __future__ import annotations

from anomap.sim.sensors.acoustic import (
    SORAMA_L642,
    AcousticImage,
    AcousticModel,
    AcousticPeak,
    acoustic_peaks,
    render_acoustic,
)
from anomap.sim.sensors.ambient import (
    DHT11_HUMIDITY,
    DHT11_TEMPERATURE,
    SHT31_HUMIDITY,
    SHT31_TEMPERATURE,
    AmbientModel,
    AmbientSamples,
    ambient_samples,
)
from anomap.sim.sensors.depth import L515, DepthImage, DepthModel, render_depth
from anomap.sim.sensors.imu import BMI085, OS1_IMU, ImuModel, ImuSamples, imu_samples
from anomap.sim.sensors.lidar import OS1_32, VLP16, LidarModel, LidarSweep, render_sweep
from anomap.sim.sensors.rgb import BLACKFLY_INSPECTION, L515_RGB, RgbImage, RgbModel, render_rgb
from anomap.sim.sensors.thermal import (
    A70,
    LEPTON_35,
    XT2_640,
    ThermalImage,
    ThermalModel,
    render_thermal,
)

__all__ = [
    "A70",
    "BLACKFLY_INSPECTION",
    "BMI085",
    "DHT11_HUMIDITY",
    "DHT11_TEMPERATURE",
    "L515",
    "L515_RGB",
    "LEPTON_35",
    "OS1_32",
    "OS1_IMU",
    "SHT31_HUMIDITY",
    "SHT31_TEMPERATURE",
    "SORAMA_L642",
    "VLP16",
    "XT2_640",
    "AcousticImage",
    "AcousticModel",
    "AcousticPeak",
    "AmbientModel",
    "AmbientSamples",
    "DepthImage",
    "DepthModel",
    "ImuModel",
    "ImuSamples",
    "LidarModel",
    "LidarSweep",
    "RgbImage",
    "RgbModel",
    "ThermalImage",
    "ThermalModel",
    "acoustic_peaks",
    "ambient_samples",
    "imu_samples",
    "render_acoustic",
    "render_depth",
    "render_rgb",
    "render_sweep",
    "render_thermal",
]
