# Writes skinstudio(1), gzip-compressed as Debian installs man pages (cmake -P):
#   -DSKINSTUDIO=path/to/skinstudio -DGZIP=path/to/gzip -DOUTPUT=skinstudio.1.gz
execute_process(COMMAND "${SKINSTUDIO}" --man OUTPUT_FILE "${OUTPUT}.1" RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "make_man_page.cmake: '${SKINSTUDIO} --man' failed (${rc})")
endif()
# -n: no name or time stamp in the archive, so the package builds reproducibly.
execute_process(COMMAND "${GZIP}" -9 -n -c "${OUTPUT}.1" OUTPUT_FILE "${OUTPUT}.part"
                RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "make_man_page.cmake: gzip failed (${rc})")
endif()
file(REMOVE "${OUTPUT}.1")
file(RENAME "${OUTPUT}.part" "${OUTPUT}")
