# The C library of interception: `make` builds libinterception.a and the example;
# `make run` replays episode.csv through it. Needs a C99 compiler and libm.
CC ?= cc
CFLAGS ?= -std=c99 -Wall -Wextra -Werror -O2
AR ?= ar
HEADERS = interception.h interception_config.h interception_casadi_step.h
OBJECTS = interception.o interception_casadi_step.o interception_config.o

.PHONY: all run clean

all: libinterception.a example

libinterception.a: $(OBJECTS)
	$(AR) rcs $@ $(OBJECTS)

interception.o: interception.c $(HEADERS)
	$(CC) $(CFLAGS) -c -o $@ interception.c

interception_casadi_step.o: interception_casadi_step.c interception_casadi_step.h
	$(CC) $(CFLAGS) -c -o $@ interception_casadi_step.c

interception_config.o: interception_config.c interception_config.h
	$(CC) $(CFLAGS) -c -o $@ interception_config.c

example.o: example.c $(HEADERS)
	$(CC) $(CFLAGS) -c -o $@ example.c

example: example.o libinterception.a
	$(CC) $(CFLAGS) -o $@ example.o libinterception.a -lm

run: example
	./example episode.csv

clean:
	rm -f $(OBJECTS) example.o libinterception.a example
