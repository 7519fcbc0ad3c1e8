"""Warp devices the tests run on: the CPU always, CUDA when a GPU is present."""

import pytest
import warp as wp

wp.config.log_level = 30  # warnings only: keep compile chatter out of test logs
wp.init()

DEVICES = ["cpu"] + (["cuda:0"] if wp.get_cuda_device_count() > 0 else [])

#: Parametrise a test over every available device.
each_device = pytest.mark.parametrize("device", DEVICES)

#: Mark tests that need a CUDA device.
needs_cuda = pytest.mark.skipif(wp.get_cuda_device_count() == 0, reason="no CUDA device")
