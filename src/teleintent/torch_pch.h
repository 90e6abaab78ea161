// Shared precompiled header for torch-using translation units (see
// src/teleintent/CMakeLists.txt). Only layers that build libtorch modules use it.
#pragma once
#include <torch/torch.h>
