// Flying camera: WASD + mouse look (pointer lock), and touch orbit for phones and tablets.
//
// The pose is (position, yaw, pitch) in degrees: yaw 0 looks north (-z), 90 east (+x); pitch 0
// is level, positive looks up.

const WALK_BLOCKS_PER_SECOND = 40;
// Cruising speed: a chunk in under a second, slow enough to watch the streaming.
const FAST_FACTOR = 5; // Shift
const MOUSE_DEGREES_PER_PIXEL = 0.12;
const TOUCH_DEGREES_PER_PIXEL = 0.25;
const PITCH_LIMIT = 89; // degrees: straight up or down would lose the yaw
const ORBIT_BLOCKS = 48;
// Touch orbit turns the camera around the point this far ahead of it.
const PINCH_BLOCKS_PER_PIXEL = 0.5; // pinching in or out moves towards or away from that point
const KEYS = {
  KeyW: [0, 0, 1], ArrowUp: [0, 0, 1], KeyS: [0, 0, -1], ArrowDown: [0, 0, -1],
  KeyA: [-1, 0, 0], ArrowLeft: [-1, 0, 0], KeyD: [1, 0, 0], ArrowRight: [1, 0, 0],
  Space: [0, 1, 0], KeyE: [0, 1, 0], KeyC: [0, -1, 0], KeyQ: [0, -1, 0],
};
const RADIANS = Math.PI / 180;

export class FlyControls {
  constructor(camera, element) {
    this.camera = camera;
    this.element = element;
    this.yaw = 0;
    this.pitch = 0;
    this.pressed = new Set();
    this.touches = new Map();
    this.pinch = null;
    this.moved = false; // set whenever the pose changes (the page writes the hash then)
    this.changed = true; // likewise, for the renderer (the page draws a frame then)
    element.addEventListener('click', () => {
      // Headless and embedded browsers may refuse: looking by dragging still works.
      Promise.resolve(element.requestPointerLock?.()).catch(() => {});
    });
    document.addEventListener('mousemove', (event) => {
      const locked = document.pointerLockElement === element;
      if (!locked && !(event.buttons & 1 && event.target === element)) return;
      this.turn(event.movementX * MOUSE_DEGREES_PER_PIXEL, -event.movementY * MOUSE_DEGREES_PER_PIXEL);
    });
    window.addEventListener('keydown', (event) => {
      if (event.target instanceof HTMLInputElement || event.target instanceof HTMLSelectElement) return;
      if (event.code in KEYS || event.code.startsWith('Shift')) {
        this.pressed.add(event.code);
        event.preventDefault();
      }
    });
    window.addEventListener('keyup', (event) => this.pressed.delete(event.code));
    window.addEventListener('blur', () => this.pressed.clear());
    element.addEventListener('pointerdown', (event) => this.touchStart(event));
    element.addEventListener('pointermove', (event) => this.touchMove(event));
    element.addEventListener('pointerup', (event) => this.touchEnd(event));
    element.addEventListener('pointercancel', (event) => this.touchEnd(event));
  }

  setPose({ x, y, z, yaw, pitch }) {
    this.camera.position.set(x, y, z);
    this.yaw = yaw;
    this.pitch = Math.max(-PITCH_LIMIT, Math.min(PITCH_LIMIT, pitch));
    this.apply();
  }

  pose() {
    const p = this.camera.position;
    return { x: p.x, y: p.y, z: p.z, yaw: this.yaw, pitch: this.pitch };
  }

  turn(dYaw, dPitch) {
    this.yaw = (((this.yaw + dYaw) % 360) + 360) % 360;
    this.pitch = Math.max(-PITCH_LIMIT, Math.min(PITCH_LIMIT, this.pitch + dPitch));
    this.apply();
  }

  apply() {
    this.camera.rotation.set(this.pitch * RADIANS, -this.yaw * RADIANS, 0, 'YXZ');
    this.moved = true;
    this.changed = true;
  }

  forward() {
    const yaw = this.yaw * RADIANS;
    const pitch = this.pitch * RADIANS;
    return [Math.sin(yaw) * Math.cos(pitch), Math.sin(pitch), -Math.cos(yaw) * Math.cos(pitch)];
  }

  /** Move by the keys held for ``seconds``. */
  update(seconds) {
    let [right, up, ahead] = [0, 0, 0];
    for (const code of this.pressed) {
      const step = KEYS[code];
      if (step) [right, up, ahead] = [right + step[0], up + step[1], ahead + step[2]];
    }
    if (right === 0 && up === 0 && ahead === 0) return;
    const fast = this.pressed.has('ShiftLeft') || this.pressed.has('ShiftRight');
    const distance = seconds * WALK_BLOCKS_PER_SECOND * (fast ? FAST_FACTOR : 1);
    const yaw = this.yaw * RADIANS;
    const [fx, fz] = [Math.sin(yaw), -Math.cos(yaw)];
    const p = this.camera.position;
    p.x += distance * (ahead * fx - right * fz);
    p.z += distance * (ahead * fz + right * fx);
    p.y += distance * up;
    this.moved = true;
    this.changed = true;
  }

  // --- touch: one finger orbits around the point ORBIT_BLOCKS ahead, two fingers pinch ---

  touchStart(event) {
    if (event.pointerType !== 'touch') return;
    this.element.setPointerCapture(event.pointerId);
    this.touches.set(event.pointerId, [event.clientX, event.clientY]);
    this.pinch = this.touches.size === 2 ? this.spread() : null;
  }

  touchMove(event) {
    const last = this.touches.get(event.pointerId);
    if (last === undefined) return;
    this.touches.set(event.pointerId, [event.clientX, event.clientY]);
    if (this.touches.size === 1) {
      this.orbit((event.clientX - last[0]) * TOUCH_DEGREES_PER_PIXEL,
        -(event.clientY - last[1]) * TOUCH_DEGREES_PER_PIXEL);
    } else if (this.touches.size === 2 && this.pinch !== null) {
      const spread = this.spread();
      const [fx, fy, fz] = this.forward();
      const step = (spread - this.pinch) * PINCH_BLOCKS_PER_PIXEL;
      this.camera.position.x += fx * step;
      this.camera.position.y += fy * step;
      this.camera.position.z += fz * step;
      this.pinch = spread;
      this.moved = true;
      this.changed = true;
    }
  }

  touchEnd(event) {
    this.touches.delete(event.pointerId);
    this.pinch = this.touches.size === 2 ? this.spread() : null;
  }

  spread() {
    const [a, b] = [...this.touches.values()];
    return Math.hypot(a[0] - b[0], a[1] - b[1]);
  }

  orbit(dYaw, dPitch) {
    const [fx, fy, fz] = this.forward();
    const p = this.camera.position;
    const target = [p.x + fx * ORBIT_BLOCKS, p.y + fy * ORBIT_BLOCKS, p.z + fz * ORBIT_BLOCKS];
    this.turn(-dYaw, -dPitch); // dragging the world one way turns the camera the other
    const [gx, gy, gz] = this.forward();
    p.set(target[0] - gx * ORBIT_BLOCKS, target[1] - gy * ORBIT_BLOCKS, target[2] - gz * ORBIT_BLOCKS);
  }
}
