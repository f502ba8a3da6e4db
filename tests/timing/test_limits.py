import dataclasses

import numpy as np
import pytest

from egoman_robot.timing import JointLimits
from tests_timing_helpers import *  # noqa: F401,F403  (placeholder removed below)
