#pragma once
/// Umbrella header: everything a program linking iloc::core needs.

#include "iloc/core/angles.h"
#include "iloc/core/errors.h"
#include "iloc/core/ground_truth.h"
#include "iloc/core/imu.h"
#include "iloc/core/session.h"
#include "iloc/core/time.h"
#include "iloc/core/version.h"
#include "iloc/core/wifi.h"
#include "iloc/io/atomic_file.h"
#include "iloc/io/ground_truth_io.h"
#include "iloc/io/ilc_reader.h"
#include "iloc/io/session_io.h"
#include "iloc/sim/scenarios.h"
#include "iloc/sim/simulator.h"
