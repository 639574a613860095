# The exported controller: `make` builds the example loop and a static library.
CC ?= cc
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -Werror -ffp-contract=off
# -ffp-contract=off: no fused multiply-add, so every product rounds as the Python
# reference's does (the commands are then identical bit for bit).

all: example libdeca_tables.a

deca_tables.o: deca_tables.c deca_tables.h
	$(CC) $(CFLAGS) -c deca_tables.c -o $@

libdeca_tables.a: deca_tables.o
	$(AR) rcs $@ deca_tables.o

example: example.c deca_tables.o deca_tables.h
	$(CC) $(CFLAGS) example.c deca_tables.o -lm -o $@

clean:
	rm -f example deca_tables.o libdeca_tables.a

.PHONY: all clean
