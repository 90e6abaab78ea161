// The Catch2 main, compiled once into an object library.
#define CATCH_CONFIG_MAIN
// GCC 12 with the sanitizers warns -Wmaybe-uninitialized inside libstdc++'s
// <regex>, which Catch2 includes (a false positive in a system header).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <catch2/catch.hpp>
#pragma GCC diagnostic pop
