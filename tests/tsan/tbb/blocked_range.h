// TSan stand-in for oneTBB: see shim.h.
#pragma once
#include "shim.h"
