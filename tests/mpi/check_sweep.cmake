# traad-sweep under mpirun (tests/mpi/CMakeLists.txt): cmake -DSWEEP=… -DSIM=… -DMPIEXEC=… -DMPIFLAGS=…
#   -DSCENARIO=… -DWORK_DIR=… -P check_sweep.cmake
#
#  1. a traad-sim batch (3 seeds × 2 fleet sizes) on 1 and on 2 ranks: the gathered CSVs and every
#     run's output are byte-identical;
#  2. resume: a second start skips every run and gathers the same CSV;
#  3. a sweep file whose runs differ in length, with a failing run: status 1, the others complete,
#     the summary says which failed; after the failing run is fixed only it runs again;
#  4. bad input: a duplicate id and a short line name the file and the line (status 2).
separate_arguments(_flags UNIX_COMMAND "${MPIFLAGS}")
file(REMOVE_RECURSE "${WORK_DIR}")
file(MAKE_DIRECTORY "${WORK_DIR}")

function(mpi_run np expect out_var)
  execute_process(COMMAND "${MPIEXEC}" ${_flags} -n ${np} "${SWEEP}" ${ARGN}
    WORKING_DIRECTORY "${WORK_DIR}" RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc STREQUAL "${expect}")
    message(FATAL_ERROR "traad-sweep ${ARGN} on ${np} rank(s): status ${rc}, expected ${expect}\n${out}\n${err}")
  endif()
  set(${out_var} "${out}${err}" PARENT_SCOPE)
endfunction()

# 1. The same batch on 1 and 2 ranks.
foreach(np 1 2)
  mpi_run(${np} 0 out --batch --sim "${SIM}" --scenario "${SCENARIO}" --vary seed=1,2,3 --vary vehicles=20,22
          --set steps=300 --gather batch${np}.csv --logs logs${np})
endforeach()
file(READ "${WORK_DIR}/batch1.csv" csv1)
file(READ "${WORK_DIR}/batch2.csv" csv2)
if(NOT csv1 STREQUAL csv2)
  message(FATAL_ERROR "the gathered CSV differs between 1 and 2 ranks:\n${csv1}\n---\n${csv2}")
endif()
string(REGEX MATCHALL "\n" _rows "${csv1}")
list(LENGTH _rows _n)
if(NOT _n EQUAL 7 OR NOT csv1 MATCHES "^id,set_seed,set_vehicles,vehicles,steps,")
  message(FATAL_ERROR "expected a header and 6 rows of id,set_seed,set_vehicles,vehicles,steps,…:\n${csv1}")
endif()
foreach(id "seed=1+vehicles=20" "seed=3+vehicles=22")
  file(READ "${WORK_DIR}/logs1/${id}.stdout" a)
  file(READ "${WORK_DIR}/logs2/${id}.stdout" b)
  if(NOT a STREQUAL b)
    message(FATAL_ERROR "run ${id}: its output differs between 1 and 2 ranks")
  endif()
endforeach()

# 2. Resume: nothing runs again, the same CSV.
mpi_run(2 0 out --batch --sim "${SIM}" --scenario "${SCENARIO}" --vary seed=1,2,3 --vary vehicles=20,22
        --set steps=300 --gather batch2.csv --logs logs2)
if(NOT out MATCHES "6 runs, 6 complete, 0 to run")
  message(FATAL_ERROR "a resumed batch ran runs again:\n${out}")
endif()
file(READ "${WORK_DIR}/batch2.csv" csv2)
if(NOT csv1 STREQUAL csv2)
  message(FATAL_ERROR "the resumed batch gathered another CSV")
endif()

# 3. Runs of different lengths, one failing; then fixed, only it runs.
file(WRITE "${WORK_DIR}/sweep.txt" "# id done command\n"
  "slow  slow.out  sh -c \"sleep 1; echo done > slow.out; echo key,value; echo x,0\"\n"
  "quick -         sh -c \"echo key,value; echo x,1\"\n"
  "bad   -         sh -c \"echo 'broken on purpose' >&2; exit 3\"\n"
  "\"quoted\" - sh -c \"echo \\\"a b\\\" > quoted.out\"\n")
mpi_run(2 1 out sweep.txt)
file(READ "${WORK_DIR}/sweep.txt.summary.csv" summary)
if(NOT summary MATCHES "bad,failed,3," OR NOT summary MATCHES "slow,ran,0," OR NOT out MATCHES "broken on purpose")
  message(FATAL_ERROR "the failing run is not reported:\n${out}\n${summary}")
endif()
file(READ "${WORK_DIR}/quoted.out" q)
if(NOT q STREQUAL "a b\n")
  message(FATAL_ERROR "a quoted argument was split: '${q}'")
endif()
file(WRITE "${WORK_DIR}/sweep.txt" "slow  slow.out  sh -c \"sleep 1; echo done > slow.out; echo key,value; echo x,0\"\n"
  "quick -         sh -c \"echo key,value; echo x,1\"\n"
  "bad   -         sh -c \"echo key,value; echo x,2\"\n")
mpi_run(2 0 out sweep.txt --gather sweep.csv)
if(NOT out MATCHES "3 runs, 2 complete, 1 to run")
  message(FATAL_ERROR "the resumed sweep did not run just the failed run:\n${out}")
endif()
file(READ "${WORK_DIR}/sweep.csv" gathered)
if(NOT gathered STREQUAL "id,x\nslow,0\nquick,1\nbad,2\n")
  message(FATAL_ERROR "the gathered sweep is not id,x in file order:\n${gathered}")
endif()

# --dry-run lists what would run and runs nothing.
file(WRITE "${WORK_DIR}/dry.txt" "one - sh -c \"echo ran > dry.out\"\n")
mpi_run(2 0 out dry.txt --dry-run)
if(NOT out MATCHES "one: sh -c echo ran > dry.out" OR EXISTS "${WORK_DIR}/dry.out")
  message(FATAL_ERROR "--dry-run did not just list the run:\n${out}")
endif()

# 4. Bad input.
file(WRITE "${WORK_DIR}/dup.txt" "a - true\n\na - true\n")
mpi_run(2 2 out dup.txt)
if(NOT out MATCHES "dup.txt:3: id 'a' already used on line 1")
  message(FATAL_ERROR "a duplicate id is not named:\n${out}")
endif()
file(WRITE "${WORK_DIR}/short.txt" "a -\n")
mpi_run(1 2 out short.txt)
if(NOT out MATCHES "short.txt:1: 2 field\\(s\\); expected <id> <done> <program>")
  message(FATAL_ERROR "a short line is not named:\n${out}")
endif()
mpi_run(1 2 out --batch --sim "${SIM}" --scenario "${SCENARIO}" --vary seed=)
if(NOT out MATCHES "--vary 'seed='")
  message(FATAL_ERROR "a bad --vary is not named:\n${out}")
endif()
message(STATUS "traad-sweep: batch identical on 1 and 2 ranks, resume, failure and bad input checked")
