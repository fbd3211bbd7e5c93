#!/bin/sh
# Regenerates the LIGGGHTS 3.8.0 reference dumps of this folder (committed test data; the
# tests only read them, they never run LIGGGHTS). Needs the Debian package: apt-get install liggghts.
#
#   once.dump    neighbour list built once (skin 5 mm, `neigh_modify once yes`): the
#                separated pair stays in the list, so it re-contacts with its old history.
#   every1.dump  list rebuilt every step (`every 1 check no`): the separated pair's history is
#                dropped at the first rebuild after the contact opened.
#   check.dump   displacement-triggered rebuilds (skin 0.11 mm, `every 1 check yes`: a rebuild
#                when sphere 2 has moved more than skin/2 = 55 um since the last build; builds at
#                steps 109, 386 (between the contacts) and 639 (during the second contact)).
#   wall.dump    one sphere bouncing on a plane and touching it again (wall.in; list built once).
set -eu
cd "$(dirname "$0")"
run() {
    liggghts -in recontact.in -log none -echo none -var SKIN "$1" -var NEIGH "$2" -var OUT "$3"
}
run 0.005 "once yes" once.dump
run 0.005 "every 1 check no" every1.dump
run 0.00011 "every 1 check yes" check.dump
liggghts -in wall.in -log none -echo none
