// Anchor translation unit for the shared torch precompiled header.
#include "torch_pch.h"
namespace teleintent {
int torch_pch_anchor() { return static_cast<int>(torch::kFloat32); }
}  // namespace teleintent
