/*
 * wheatnav motor-controller link protocol (shared constants).
 *
 * Frame (all multi-byte fields little-endian):
 *   0xA5 0x5A | LEN | SEQ | TYPE | PAYLOAD[LEN] | CRC16 lo | CRC16 hi
 * CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no xorout)
 * over LEN, SEQ, TYPE and PAYLOAD.  docs/motor-protocol.md is the reference;
 * src/wheatnav/motor/protocol.py must agree with this file.
 */
#ifndef WHEATNAV_PROTOCOL_H
#define WHEATNAV_PROTOCOL_H

#define PROTO_SYNC0 0xA5
#define PROTO_SYNC1 0x5A
#define PROTO_VERSION 1
#define PROTO_MAX_PAYLOAD 32

/* host -> controller */
#define MSG_PING 0x01        /* no payload -> MSG_PONG */
#define MSG_DRIVE 0x02       /* i16 steer_cdeg, i16 speed_mmps, u8 flags -> MSG_TELEMETRY */
#define MSG_STOP 0x03        /* no payload -> MSG_TELEMETRY */
#define MSG_ESTOP_RESET 0x04 /* no payload -> MSG_TELEMETRY */
#define MSG_ESTOP 0x05       /* no payload: software emergency stop -> MSG_TELEMETRY */
#define MSG_GET_STATUS 0x06  /* no payload -> MSG_TELEMETRY */

/* controller -> host */
#define MSG_PONG 0x81
#define MSG_TELEMETRY 0x82
#define MSG_NACK 0x83

#define DRIVE_FLAG_CUTTER 0x01

/* controller states (telemetry "state") */
#define STATE_STOPPED 0 /* motors off: power-on, stop command or command timeout */
#define STATE_RUNNING 1 /* following DRIVE commands */
#define STATE_ESTOP 2   /* emergency stop latched until MSG_ESTOP_RESET */
#define STATE_FAULT 3   /* steering feedback fault latched until MSG_ESTOP_RESET */

/* telemetry "flags" */
#define TFLAG_ESTOP_INPUT 0x01  /* e-stop input asserted right now */
#define TFLAG_TIMEOUT 0x02      /* last stop was a command timeout */
#define TFLAG_CUTTER 0x04       /* cutter output on */
#define TFLAG_STEER_DC 0x08     /* steering is a DC motor + potentiometer */
#define TFLAG_POT_FAULT 0x10    /* potentiometer reading out of range */
#define TFLAG_STALL_FAULT 0x20  /* steering did not reach its target in time */
#define TFLAG_SW_ESTOP 0x40     /* e-stop latched by MSG_ESTOP */

/* NACK reasons */
#define NACK_UNKNOWN_TYPE 1
#define NACK_BAD_LENGTH 2
#define NACK_ESTOP_ACTIVE 3 /* reset refused: e-stop input still asserted */

#define STEER_MODE_SERVO 0
#define STEER_MODE_DC 1

#endif
