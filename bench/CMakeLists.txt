find_package(benchmark REQUIRED)

# simbelief_add_benchmark(name): builds bench_<name>.cpp into bench_<name> (Eigen's benchmarks/ style).
function(simbelief_add_benchmark name)
  add_executable(bench_${name} bench_${name}.cpp)
  target_link_libraries(bench_${name} PRIVATE simbelief::simbelief benchmark::benchmark)
  target_compile_definitions(bench_${name} PRIVATE NDEBUG)
  simbelief_target_options(bench_${name})
endfunction()

simbelief_add_benchmark(peak)
simbelief_add_benchmark(mlp)
simbelief_add_benchmark(gru)
simbelief_add_benchmark(sac_update)
simbelief_add_benchmark(belief)
simbelief_add_benchmark(latent_dynamics)
simbelief_add_benchmark(meta_trainer)
simbelief_add_benchmark(panda)

# Env steps/s of the MuJoCo task suites, adapter beside a raw mj_step loop (-DSIMBELIEF_WITH_MUJOCO=ON).
if(SIMBELIEF_WITH_MUJOCO)
  simbelief_add_benchmark(mujoco)
  target_link_libraries(bench_mujoco PRIVATE simbelief::mujoco)
endif()

# Env steps/s of the Panda tasks on the Bullet backends, beside the kinematic Reach (-DSIMBELIEF_WITH_BULLET=ON).
if(SIMBELIEF_WITH_BULLET)
  simbelief_add_benchmark(bullet)
  target_link_libraries(bench_bullet PRIVATE simbelief::bullet)
endif()
