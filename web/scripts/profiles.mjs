// Copies the WebXR input profiles the page draws controllers and hands from into dist/profiles,
// so nothing is fetched from the internet at run time (three.js' model factories default to a
// CDN). Only the listed profiles are bundled (the whole package is ~100 MB); a controller whose
// profile is not here is drawn with the generic-trigger model.
import { cpSync, mkdirSync, readFileSync, writeFileSync } from 'node:fs';
import { dirname, join } from 'node:path';
import { fileURLToPath } from 'node:url';

const here = dirname(fileURLToPath(import.meta.url));
const source = join(here, '..', 'node_modules', '@webxr-input-profiles', 'assets', 'dist', 'profiles');
const target = join(here, '..', 'dist', 'profiles');

/** Meta Quest 2/3/3S/Pro (what IWER emulates too), the generic fallback and the hand mesh. */
export const PROFILES = [
  'meta-quest-touch-plus',
  'meta-quest-touch-plus-v2',
  'meta-quest-touch-pro',
  'oculus-touch-v2',
  'oculus-touch-v3',
  'generic-trigger',
  'generic-hand',
];

const list = JSON.parse(readFileSync(join(source, 'profilesList.json'), 'utf8'));
const kept = {};
mkdirSync(target, { recursive: true });
for (const id of PROFILES) {
  if (!list[id]) throw new Error(`no input profile ${id} in @webxr-input-profiles/assets`);
  kept[id] = list[id];
  cpSync(join(source, id), join(target, id), {
    recursive: true,
    // generic-trigger's handedness-less model is never asked for by a left or right controller.
    filter: (path) => !path.endsWith('none.glb'),
  });
}
writeFileSync(join(target, 'profilesList.json'), JSON.stringify(kept, null, 2));
