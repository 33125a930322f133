# Desktop integration and the Debian package (docs/packaging.md): desktop entry, MIME types,
# AppStream metadata, icons, the man page, udev rules, licences, and CPack's DEB generator.
# Everything installs under GNUInstallDirs' layout; `scripts/package.sh` builds the .deb.

set(SKIN_APP_ID "org.skinstudio.skinstudio")
set(SKIN_HOMEPAGE_URL "" CACHE STRING
    "The project's public web page (AppStream url, Debian Homepage); empty: none is listed")
set(SKIN_SCREENSHOT_BASE_URL "" CACHE STRING
    "Where docs/images is published, for the AppStream screenshots; empty: none are listed")
set(SKIN_PACKAGE_MAINTAINER "The skinstudio developers" CACHE STRING
    "The Debian package's Maintainer field (Name <email>)")
# The release's date comes from the newest entry of the Debian changelog (debian/changelog.in,
# its trailer filled in with SKIN_PACKAGE_MAINTAINER), which must name PROJECT_VERSION: one place
# to update for a release (AppStream needs the date too).
file(STRINGS "${CMAKE_CURRENT_SOURCE_DIR}/debian/changelog.in" changelog_lines)
list(GET changelog_lines 0 changelog_head)
if(NOT changelog_head MATCHES "^skinstudio \\(${PROJECT_VERSION}\\) ")
  message(FATAL_ERROR "packaging/debian/changelog.in: the newest entry is '${changelog_head}', "
                      "not version ${PROJECT_VERSION}")
endif()
set(months Jan Feb Mar Apr May Jun Jul Aug Sep Oct Nov Dec)
foreach(line IN LISTS changelog_lines)
  if(line MATCHES "^ -- .+  [A-Z][a-z][a-z], ([0-9]+) ([A-Z][a-z][a-z]) ([0-9][0-9][0-9][0-9]) ")
    list(FIND months "${CMAKE_MATCH_2}" month)
    math(EXPR month "${month} + 1")
    string(LENGTH "${CMAKE_MATCH_1}" day_digits)
    set(day "${CMAKE_MATCH_1}")
    if(day_digits EQUAL 1)
      set(day "0${day}")
    endif()
    if(month LESS 10)
      set(month "0${month}")
    endif()
    set(SKIN_RELEASE_DATE "${CMAKE_MATCH_3}-${month}-${day}")
    break()
  endif()
endforeach()
if(NOT SKIN_RELEASE_DATE)
  message(FATAL_ERROR "packaging/debian/changelog.in: no ' -- NAME  DATE' line in the newest entry")
endif()

# The build tools below run while building; the sanitizer preset's leak checker would fail the
# build on Qt's process-lifetime allocations, which the test preset suppresses the same way.
set(run_tool "${CMAKE_COMMAND}" -E env ASAN_OPTIONS=detect_leaks=0)

# --- icons: the SVG, and PNGs rendered from it so that they cannot drift apart --------------
find_package(Qt6 6.4 REQUIRED COMPONENTS Gui Svg)
add_executable(skin_render_icon render_icon.cpp)
target_link_libraries(skin_render_icon PRIVATE Qt6::Gui Qt6::Svg skin_project_options)
set(icon_svg "${CMAKE_CURRENT_SOURCE_DIR}/icons/${SKIN_APP_ID}.svg")
set(icon_sizes 16 22 24 32 48 64 128 256 512)
set(icon_dir "${CMAKE_CURRENT_BINARY_DIR}/icons")
set(icon_pngs)
foreach(size IN LISTS icon_sizes)
  list(APPEND icon_pngs "${icon_dir}/${size}x${size}.png")
endforeach()
add_custom_command(
  OUTPUT ${icon_pngs}
  COMMAND ${run_tool} $<TARGET_FILE:skin_render_icon> "${icon_svg}" "${icon_dir}" ${icon_sizes}
  DEPENDS skin_render_icon "${icon_svg}"
  COMMENT "Rendering the application icon"
  VERBATIM)

# --- the man page, from the command table (`skinstudio --man`; test_cli keeps it in sync) -----
find_program(GZIP_PROGRAM gzip REQUIRED)
set(man_page "${CMAKE_CURRENT_BINARY_DIR}/skinstudio.1.gz")
add_custom_command(
  OUTPUT "${man_page}"
  COMMAND ${run_tool} "${CMAKE_COMMAND}" "-DSKINSTUDIO=$<TARGET_FILE:skinstudio>" "-DGZIP=${GZIP_PROGRAM}"
          "-DOUTPUT=${man_page}" -P "${CMAKE_CURRENT_SOURCE_DIR}/make_man_page.cmake"
  DEPENDS skinstudio "${CMAKE_CURRENT_SOURCE_DIR}/make_man_page.cmake"
  COMMENT "Generating skinstudio(1)"
  VERBATIM)

# --- AppStream metadata ---------------------------------------------------------------------
set(metainfo "${CMAKE_CURRENT_BINARY_DIR}/${SKIN_APP_ID}.metainfo.xml")
set(metainfo_in "${CMAKE_CURRENT_SOURCE_DIR}/${SKIN_APP_ID}.metainfo.xml.in")
add_custom_command(
  OUTPUT "${metainfo}"
  COMMAND "${CMAKE_COMMAND}" "-DINPUT=${metainfo_in}" "-DOUTPUT=${metainfo}"
          "-DVERSION=${PROJECT_VERSION}" "-DRELEASE_DATE=${SKIN_RELEASE_DATE}"
          "-DHOMEPAGE_URL=${SKIN_HOMEPAGE_URL}" "-DSCREENSHOT_BASE_URL=${SKIN_SCREENSHOT_BASE_URL}"
          "-DIMAGE_DIR=${PROJECT_SOURCE_DIR}/docs/images"
          -P "${CMAKE_CURRENT_SOURCE_DIR}/make_metainfo.cmake"
  DEPENDS "${metainfo_in}" "${CMAKE_CURRENT_SOURCE_DIR}/make_metainfo.cmake"
  COMMENT "Generating the AppStream metainfo"
  VERBATIM)

# --- Debian's copyright file: the project's licence, then NOTICE (the shipped data's) --------
set(copyright "${CMAKE_CURRENT_BINARY_DIR}/copyright")
file(READ "${PROJECT_SOURCE_DIR}/LICENSE" license_text)
file(READ "${PROJECT_SOURCE_DIR}/NOTICE" notice_text)
# Written verbatim (no @VAR@ substitution in the texts), and copied only when it changed. Debian
# ships the Apache licence's text in common-licenses (LICENSES/ in the doc folder has it too).
file(WRITE "${copyright}.new"
     "skinstudio ${PROJECT_VERSION}\n\n${license_text}\n\n${notice_text}\n"
     "On Debian systems the complete text of the Apache License 2.0 is in\n"
     "/usr/share/common-licenses/Apache-2.0.\n")
configure_file("${copyright}.new" "${copyright}" COPYONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
             "${PROJECT_SOURCE_DIR}/LICENSE" "${PROJECT_SOURCE_DIR}/NOTICE")

# --- Debian's changelog.gz (a native package has one) ----------------------------------------
configure_file(debian/changelog.in changelog @ONLY)
set(changelog "${CMAKE_CURRENT_BINARY_DIR}/changelog.gz")
add_custom_command(
  OUTPUT "${changelog}"
  COMMAND sh -c "\"$1\" -9 -n -c \"$2\" > \"$3\"" gzip "${GZIP_PROGRAM}"
          "${CMAKE_CURRENT_BINARY_DIR}/changelog" "${changelog}"
  DEPENDS "${CMAKE_CURRENT_BINARY_DIR}/changelog"
  COMMENT "Compressing the Debian changelog"
  VERBATIM)

add_custom_target(skin_desktop_files ALL DEPENDS ${icon_pngs} "${man_page}" "${metainfo}"
                                                 "${changelog}")

# --- install layout -------------------------------------------------------------------------
install(FILES "${SKIN_APP_ID}.desktop" DESTINATION "${CMAKE_INSTALL_DATADIR}/applications")
install(FILES "${metainfo}" DESTINATION "${CMAKE_INSTALL_DATADIR}/metainfo")
install(FILES "${SKIN_APP_ID}.mime.xml" DESTINATION "${CMAKE_INSTALL_DATADIR}/mime/packages"
        RENAME "${SKIN_APP_ID}.xml")
install(FILES "${icon_svg}" DESTINATION "${CMAKE_INSTALL_DATADIR}/icons/hicolor/scalable/apps")
foreach(size IN LISTS icon_sizes)
  install(FILES "${icon_dir}/${size}x${size}.png"
          DESTINATION "${CMAKE_INSTALL_DATADIR}/icons/hicolor/${size}x${size}/apps"
          RENAME "${SKIN_APP_ID}.png")
endforeach()
install(FILES "${man_page}" DESTINATION "${CMAKE_INSTALL_MANDIR}/man1")
# udev reads rules from /usr/lib/udev/rules.d (and /etc/udev/rules.d), not from a libdir with a
# multiarch triplet, hence the literal path under the prefix.
install(FILES udev/70-skinstudio-led.rules DESTINATION lib/udev/rules.d)
install(FILES "${copyright}" "${changelog}" "${PROJECT_SOURCE_DIR}/NOTICE" "${PROJECT_SOURCE_DIR}/LICENSE"
              "${PROJECT_SOURCE_DIR}/README.md"
        DESTINATION "${CMAKE_INSTALL_DOCDIR}")
install(DIRECTORY "${PROJECT_SOURCE_DIR}/LICENSES/" DESTINATION "${CMAKE_INSTALL_DOCDIR}/LICENSES")
install(FILES udev/78-skinstudio-rig-cameras.rules DESTINATION "${CMAKE_INSTALL_DOCDIR}/examples")
install(DIRECTORY "${PROJECT_SOURCE_DIR}/docs/" DESTINATION "${CMAKE_INSTALL_DOCDIR}/docs"
        FILES_MATCHING PATTERN "*.md" PATTERN "*.png" PATTERN "*.csv")

# --- the Debian package ---------------------------------------------------------------------
set(CPACK_GENERATOR "DEB")
set(CPACK_PACKAGE_NAME "skinstudio")
set(CPACK_PACKAGE_VENDOR "The skinstudio developers")
set(CPACK_PACKAGE_VERSION "${PROJECT_VERSION}")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "practical spectral skin measurement and reconstruction")
set(CPACK_PACKAGING_INSTALL_PREFIX "/usr")
set(CPACK_STRIP_FILES TRUE)
set(CPACK_PACKAGE_DIRECTORY "${PROJECT_BINARY_DIR}/package")
set(CPACK_DEBIAN_FILE_NAME "DEB-DEFAULT")
set(CPACK_DEBIAN_PACKAGE_MAINTAINER "${SKIN_PACKAGE_MAINTAINER}")
set(CPACK_DEBIAN_PACKAGE_SECTION "science")
set(CPACK_DEBIAN_PACKAGE_PRIORITY "optional")
if(SKIN_HOMEPAGE_URL)
  set(CPACK_DEBIAN_PACKAGE_HOMEPAGE "${SKIN_HOMEPAGE_URL}")
endif()
# The libraries the binary links, libgphoto2 and its port library among them, come from
# dpkg-shlibdeps. What it loads at run time without linking: Qt's platform plugins (xcb and
# offscreen are in libqt6gui6; Wayland's are separate) and libgphoto2's camera and port drivers
# (shipped in those same libgphoto2 packages).
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "qt6-wayland, shared-mime-info, hicolor-icon-theme, udev")
# CPack puts the summary on the first line and indents these lines below it.
set(CPACK_PACKAGE_DESCRIPTION
    "skinstudio estimates per-pixel maps of melanin and haemoglobin from photographs
taken in a multispectral LED sphere by nine DSLRs, or from a Miravex Antera 3D
export, and renders them back as the skin would look under any light
(Gitlina et al., EGSR 2020). It drives the cameras through libgphoto2 and the
LED controller over USB, journals capture sessions, and fits, edits and
relights parameter maps, in a Qt desktop application and on the command line.")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    "${CMAKE_CURRENT_SOURCE_DIR}/debian/postinst;${CMAKE_CURRENT_SOURCE_DIR}/debian/postrm")
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION TRUE)
include(CPack)
