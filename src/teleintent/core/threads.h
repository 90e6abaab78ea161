// Thread settings applied once at start-up (BRIEF §6): torch's intra-op pool
// and OpenBLAS are set explicitly, because torch::set_num_threads does not
// limit Debian's OpenBLAS and the two oversubscribe 2 cores (~4x slower).
#pragma once

namespace teleintent {

struct ThreadSettings {
  int intra_op = 1;  // torch intra-op (OpenMP) threads; 0 in a config: the command's `threads`
  int blas = 1;      // OpenBLAS threads; 0 in a config: 1
  template <class V>
  void visit(V& v) {
    v("intra_op", intra_op, 0, 256, "torch intra-op threads (torch::set_num_threads); 0 = the top-level `threads`");
    v("blas", blas, 0, 256, "OpenBLAS threads (openblas_set_num_threads); 0 = 1; keep intra_op*blas <= cores");
  }
};

void apply_thread_settings(const ThreadSettings& s);
// What is in force now (OpenBLAS: -1 when OpenBLAS is not the loaded BLAS).
int torch_threads();
int blas_threads();

}  // namespace teleintent
