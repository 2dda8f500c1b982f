#!/bin/sh
# The firmware link needs nothing from the C library but memcpy, memcmp, memset, strcpy and strlen,
# and lcm-gen's C code nothing but those and the malloc/free of the functions the link never calls
# (_copy, _destroy, decoding strings): no OS call, no I/O, no liblcm. Usage: check_symbols.sh NM LINK TYPES
nm=$1 link=$2 types=$3
undefined() { "$nm" -u "$1" | awk 'NF == 2 { print $2 }' | grep -v '^relayrig_\|^__relayrig_\|^rrlink_' | sort -u; }
bad=$(undefined "$link" | grep -vxE 'memcpy|memcmp|memset|strcpy|strlen')
bad_types=$(undefined "$types" | grep -vxE 'memcpy|strlen|malloc|free|_GLOBAL_OFFSET_TABLE_')
if [ -n "$bad$bad_types" ]; then
  echo "unexpected external symbols: $bad $bad_types"
  exit 1
fi
echo "link: $(undefined "$link" | tr '\n' ' ')"
echo "types: $(undefined "$types" | tr '\n' ' ')"
