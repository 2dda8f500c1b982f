// plantsim: thin main over the relayrig_plantsim library (plantsim/cli.hpp).
#include <iostream>

#include "plantsim/cli.hpp"

int main(int argc, char** argv) { return relayrig::plantsim::run_cli(argc, argv, std::cout, std::cerr); }
